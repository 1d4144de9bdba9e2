# graphcal data-set manifest (docs/datasets.md) for ../shared/data/visp_franka_eye_in_hand_2025:
#   graphcal calibrate ../shared/data/visp_franka_eye_in_hand_2025 --manifest examples/datasets/visp_franka_eye_in_hand_2025.yaml
# ViSP's Franka Panda eye-in-hand data (github.com/lagadic/visp, apps/calibration/hand-eye/data-eye-in-hand/, last
# changed in 34ac4573; GPL-2.0-or-later, held-out test data). Facts from the set's SOURCE.md and its files.
graphcal_dataset: 1
name: visp_franka_eye_in_hand_2025
setup: moving                  # SOURCE.md: a RealSense D435 on the end-effector (the files do not say)
indices: [1, 2, 3, 4, 5, 6, 7, 8]
images: franka_image-{i}.png   # 640x480 PNG, one per robot pose with the same index
robot_poses:
  format: visp_pose_vector     # vpPoseVector YAML: tx ty tz (m), theta-u (rad)
  files: franka_pose_rPe_{i}.yaml
  unit: m
  transform: base_H_tool       # rMe: the end-effector in the robot base
camera:
  format: visp_xml             # RealSense factory intrinsics, no distortion
  file: franka_camera.xml
target:                        # chessboard-data.txt: "Chessboard / 9 x 6 / square size: 0.0236 m"
  kind: chessboard
  cols: 9
  rows: 6
  square: 0.0236
  unit: m
