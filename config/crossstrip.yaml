# Parameters of the crossstrip_ros nodes, SI units (REP-103).
# Start any node with: --ros-args --params-file config/crossstrip.yaml
/**:
  ros__parameters:
    # The robot (Remirez & Webster 2015 prototype).
    length: 0.078                  # centreline length L of the sheath (m)
    sheath_inner_diameter: 0.004   # inner diameter d of the sheath (m)
    # Calibration (model_report --calibrate writes these; 0 is the paper's model).
    length_change: 0.0             # centreline length L + length_change * q1
    q1_offset: 0.0                 # the model uses q1 - q1_offset (m)
    q2_offset: 0.0                 # the model uses q2 - q2_offset (m)
    joint_names: ["q1", "q2"]      # strip insertion, crossover disc position
    # Joint limits: the paper's validated range (m).
    q1_limits: [-0.004, 0.004]
    q2_limits: [0.020, 0.050]
    base_frame: crossstrip_base
