# graphcal data-set manifest (docs/datasets.md) for ../shared/data/rct_test_set_charuco_static_camera:
#   graphcal calibrate ../shared/data/rct_test_set_charuco_static_camera --manifest examples/datasets/rct_test_set_charuco_static_camera.yaml
# Robot Cal Tools' test_set_charuco (github.com/Jmeyer1292/robot_cal_tools, commit 2089a06d, rct_examples/data/;
# Apache-2.0), all 16 images. Facts from the set's SOURCE.md and its files.
graphcal_dataset: 1
name: rct_test_set_charuco_static_camera
setup: stationary              # a fixed camera, the board on the wrist (pose_guesses.yaml has base_to_camera_guess)
pairs: {format: rct_cal_data, file: cal_data.yaml}
robot_poses:
  format: rct_yaml             # x y z (m), qx qy qz qw (scalar last)
  unit: m
  transform: base_H_tool       # the wrist in the robot base
camera:                        # the calibrated AVT Mako intrinsics, as RCT's examples use (camera_intr.yaml is nominal)
  format: rct_intrinsics
  file: camera_intr_calibrated.yaml
target:                        # target.yaml: CharucoGridTargetFinder, rows 7, cols 5 (squares), chessboard_dim,
  kind: charuco                # aruco_marker_dim, dictionary 10 = DICT_6X6_250
  squares_x: 5
  squares_y: 7
  square: 0.036195
  marker: 0.018256
  dictionary: 10
  unit: m
start:                         # the camera guess does not depend on the board's frame convention
  base_H_cam: {format: rct_pose_guesses, file: pose_guesses.yaml, key: base_to_camera_guess}
notes:
- "camera: camera_intr_calibrated.yaml, as RCT's examples use"
- "images/2.png shows only 4 ChArUco corners: it is reported and left out"
- "wrist_to_target_guess is not used: RCT's ChArUco frame (older OpenCV) may differ from graphcal's"
