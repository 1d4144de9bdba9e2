# graphcal data-set manifest (docs/datasets.md) for ../shared/data/rct_test_set_10x10_eye_in_hand:
#   graphcal calibrate ../shared/data/rct_test_set_10x10_eye_in_hand --manifest examples/datasets/rct_test_set_10x10_eye_in_hand.yaml
# Robot Cal Tools' test_set_10x10 (github.com/Jmeyer1292/robot_cal_tools, commit 2089a06d, rct_examples/data/;
# Apache-2.0). Facts from the set's SOURCE.md and its files.
graphcal_dataset: 1
name: rct_test_set_10x10_eye_in_hand
setup: moving                  # camera on the wrist (pose_guesses.yaml has wrist_to_camera_guess)
pairs: {format: rct_cal_data, file: cal_data.yaml}    # RCT's image/pose list, in its order (0, 1, 10, ..., 9)
robot_poses:
  format: rct_yaml             # x y z (m), qx qy qz qw (scalar last)
  unit: m
  transform: base_H_tool       # the wrist (tool0) in the robot base
camera:                        # the nominal intrinsics (fx = fy = 550), as RCT's examples and the successor's unit
  format: rct_intrinsics       # test use; camera_intr_calibrated.yaml is RCT's intrinsic calibration example
  file: camera_intr.yaml
target:                        # target.yaml: ModifiedCircleGridTargetFinder, rows 10, cols 10, spacing 0.0254 m;
  kind: modified_circle_grid   # the dot sizes only in SOURCE.md (the printed sheet): 10 mm, big dot 20 mm
  rows: 10
  cols: 10
  spacing: 0.0254
  diameter: 0.01
  big_dot_diameter: 0.02
  unit: m
start:                         # RCT's start guesses (pose_guesses.yaml, RCT's a_to_b = graphcal's a_H_b)
  tool_H_cam: {format: rct_pose_guesses, file: pose_guesses.yaml, key: wrist_to_camera_guess}
  base_H_cal: {format: rct_pose_guesses, file: pose_guesses.yaml, key: base_to_target_guess}   # graphcal's grid
                               # frame is RCT's (big dot = origin, z toward the camera), so this guess applies
notes:
- "camera: the nominal intrinsics (camera_intr.yaml), as RCT's examples and the successor's unit test use"
- "target: dots 10 mm, big dot 20 mm (the printed sheet); frame as RCT's, so base_to_target_guess applies"
