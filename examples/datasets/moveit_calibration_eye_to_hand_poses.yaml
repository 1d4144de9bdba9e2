# graphcal data-set manifest (docs/datasets.md) for ../shared/data/moveit_calibration_eye_to_hand_poses:
#   graphcal calibrate ../shared/data/moveit_calibration_eye_to_hand_poses --manifest examples/datasets/moveit_calibration_eye_to_hand_poses.yaml
# MoveIt Calibration's solver unit-test data (github.com/moveit/moveit_calibration, commit a883ec29,
# handeye_calibration_solver/test/pose_samples.json; BSD-3-Clause): 50 real pose pairs. Facts from the set's SOURCE.md.
graphcal_dataset: 1
name: moveit_calibration_eye_to_hand_poses
setup: stationary              # the unit test's setup EYE_TO_HAND (the JSON does not say)
robot_poses:
  format: json_4x4             # a list of samples [eef_wrt_world, obj_wrt_sensor], 4x4 row-major, metres
  file: pose_samples.json
  select: 0
  unit: m
  transform: base_H_tool       # eef_wrt_world: the end-effector in the robot base
target_poses:
  format: json_4x4
  file: pose_samples.json
  select: 1
  unit: m
  transform: cam_H_target      # obj_wrt_sensor: the calibration object in the camera
