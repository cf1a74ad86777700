# The simulated arm's node graph, in start order: what `force_experiment demo --arm` (`make
# demo-arm`, through sim_stage.graph.supervisor) starts - config/graph.yaml's, with the 6-joint
# sim_arm in place of the 1-D stage and the controller driving every joint from its URDF
# (config/arm_joint_positions.yaml). Same format as graph.yaml.
nodes:
  - name: bag_recorder
    package: force_control_bags
    executable: bag_recorder
    params_files: []
  - name: outer_force_controller
    package: force_control
    executable: outer_force_controller
    params_files: [outer_force_controller.yaml, arm_joint_positions.yaml]
    lockstep_parameters: {use_sim_time: true}
  - name: sim_arm
    package: sim_stage
    executable: sim_arm
    params_files: []
    lockstep_parameters: {mode: lockstep, wait_for_controller_s: 60.0}
