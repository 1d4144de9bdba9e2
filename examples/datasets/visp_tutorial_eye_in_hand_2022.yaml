# graphcal data-set manifest (docs/datasets.md) for ../shared/data/visp_tutorial_eye_in_hand_2022:
#   graphcal calibrate ../shared/data/visp_tutorial_eye_in_hand_2022 --manifest examples/datasets/visp_tutorial_eye_in_hand_2022.yaml
# ViSP's eye-in-hand tutorial data (github.com/lagadic/visp, commit b678d104, tutorial/calibration/; GPL-2.0-or-later,
# held-out test data: the files stay in ../shared/data). Facts below from the set's SOURCE.md unless noted.
graphcal_dataset: 1
name: visp_tutorial_eye_in_hand_2022
setup: moving                  # SOURCE.md: the camera sits on the end-effector (eye-in-hand)
indices: [1, 2, 3, 4, 5, 6, 7, 8]
images: image-{i}.png          # 640x480 PNG, one per robot pose with the same index
robot_poses:
  format: visp_pose_vector     # vpPoseVector YAML: tx ty tz (m), theta-u (rad)
  files: pose_fPe_{i}.yaml
  unit: m                      # ViSP's definition
  transform: base_H_tool       # fMe: the end-effector in the robot base
camera:
  format: visp_xml             # factory-like RealSense intrinsics, no distortion
  file: camera.xml
target:                        # no pattern file ships; the tutorial text: "Each square of the calibration grid is
  kind: chessboard             # 0.0262 m large", detected with OpenCV's 9 x 6 inner-corner pattern
  cols: 9
  rows: 6
  square: 0.0262
  unit: m
reference:                     # SOURCE.md "Reference result": eMc printed in the tutorial text, computed by ViSP
  tool_H_cam:                  # (a pose-chain error, not the reprojection error graphcal minimises)
    matrix:
    - [0.9997661247, -0.02056658567, 0.006686659472, -0.03609519439]
    - [0.02054910044, 0.9997852711, 0.002673221616, -0.05872368236]
    - [-0.006740202695, -0.002535191578, 0.9999740709, 0.03030957892]
    - [0, 0, 0, 1]
    unit: m
  source: ViSP tutorial-calibration-extrinsic.dox (commit b678d104), eMc computed by ViSP (pose-chain error)
notes:
- "target: 9 x 6 inner corners, 0.0262 m squares (the tutorial text; no pattern file ships)"
