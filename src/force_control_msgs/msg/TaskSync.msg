# A task node's word to the controller it streams targets to, under sim time only (a lockstep
# graph): published on <controller>/target_sync once the task node has handled the sample
# stamped header.stamp, when every target it will send for that instant has been sent. A
# controller on sim time waits for it (and for the targets it names) before it controls that
# sample, so a lockstep run with a task node is the same every time. Real time never uses it.

std_msgs/Header header                # stamp: the sample handled (its joint state's)
builtin_interfaces/Time target_stamp  # the newest target pose and twist sent, stamped so (zero: none yet)
