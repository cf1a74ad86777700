# A simulated stage's ground truth for one sample, published by sim_stage on ~/ground_truth
# (/sim_stage/ground_truth) beside the sample's wrench and joint state: what a real arm's
# sensors cannot say. For recorders and analysis only; the controller never subscribes to it.
# SI units throughout; each field's name ends with its unit.

std_msgs/Header header                # stamp: the sample's (as its wrench and joint state)
float64 contact_force_n               # the true contact force: before the sensor's bias, noise, quantisation and latency
float64 position_m                    # the axis position
float64 velocity_m_per_s              # the axis velocity
float64 velocity_reference_m_per_s    # what the servo asked of its velocity loop at the sample (under the command held before it)
float64 stiffness_n_per_m             # the environment's stiffness at the sample (its compliance is 1 / stiffness)
