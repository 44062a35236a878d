# Parameters of the firefight node graph, in the standard ROS 2 params-file format, for the static
# suite (1 simulator, 1 command centre, 3 bases, 10 UAVs). Hand it to any node:
#   python -m uav_node.node --ros-args -r __node:=uav_3 -r __ns:=/firefight --params-file ros2_ws/params.yaml
# ros2_ws/launch.py writes a copy for each run with the suite, seed, policy and files it is given
# (and the node sections another suite needs), and hands that to every node.
# `/**` holds what every node of one graph must share; each node's own section follows.
/**:
  ros__parameters:
    suite: static            # static, dynamic-low|medium|high, scale-small|medium|large
    scenario_file: ""        # a scenario YAML (may `extends:` a suite) instead of the suite
    levels_file: ""          # the levels' configuration ("": the shipped firefight/levels/levels.yaml)
    policy: scripted         # scripted, random, or a policy folder (python training/export.py --random --out DIR)
    sample: false            # with a policy folder: sample the masked heads instead of argmax

/firefight/sim:
  ros__parameters:
    seed: 0                  # the layout seed (evaluation uses 0..N-1)
    flight_mode: planned     # planned (around no-fly zones) or direct
    mode: lockstep           # lockstep (each step once every UAV's command is in) or realtime
    lockstep_timeout_s: 5.0  # lockstep: wall seconds before a step advances without a missing command
    realtime_factor: 1.0     # realtime: sim seconds per wall second (10.0: a 10 s step every second)
    start_timeout_s: 120.0   # wall seconds to wait for every node to match (0: for ever)
    trace_file: ""           # write the episode's trace (JSON lines, as `firefight sim --trace`)
    result_file: ""          # write the metrics and the transport's figures (JSON)
    method: scripted         # the method label in the metrics
    exit_when_done: false    # stop when the episode ends (launch.py sets true)
    trace_drain_s: 5.0       # at the end, wall seconds to wait for messages still in flight
    inject_file: ""          # fires and failures to inject at their steps (YAML list, as `firefight sim --inject`)

/firefight/cca:
  ros__parameters:
    use_sim_time: false

/firefight/ba_0:
  ros__parameters:
    use_sim_time: false
    base_id: 0
/firefight/ba_1:
  ros__parameters:
    use_sim_time: false
    base_id: 1
/firefight/ba_2:
  ros__parameters:
    use_sim_time: false
    base_id: 2

/firefight/uav_0:
  ros__parameters:
    use_sim_time: false
    uav_id: 0
/firefight/uav_1:
  ros__parameters:
    use_sim_time: false
    uav_id: 1
/firefight/uav_2:
  ros__parameters:
    use_sim_time: false
    uav_id: 2
/firefight/uav_3:
  ros__parameters:
    use_sim_time: false
    uav_id: 3
/firefight/uav_4:
  ros__parameters:
    use_sim_time: false
    uav_id: 4
/firefight/uav_5:
  ros__parameters:
    use_sim_time: false
    uav_id: 5
/firefight/uav_6:
  ros__parameters:
    use_sim_time: false
    uav_id: 6
/firefight/uav_7:
  ros__parameters:
    use_sim_time: false
    uav_id: 7
/firefight/uav_8:
  ros__parameters:
    use_sim_time: false
    uav_id: 8
/firefight/uav_9:
  ros__parameters:
    use_sim_time: false
    uav_id: 9
