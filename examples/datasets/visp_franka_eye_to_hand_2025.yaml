# graphcal data-set manifest (docs/datasets.md) for ../shared/data/visp_franka_eye_to_hand_2025:
#   graphcal calibrate ../shared/data/visp_franka_eye_to_hand_2025 --manifest examples/datasets/visp_franka_eye_to_hand_2025.yaml
# ViSP's Franka Panda eye-to-hand data (github.com/lagadic/visp, apps/calibration/hand-eye/data-eye-to-hand/, commit
# e82a2fff; GPL-2.0-or-later, held-out test data). Facts from the set's SOURCE.md and its files.
graphcal_dataset: 1
name: visp_franka_eye_to_hand_2025
setup: stationary              # SOURCE.md: a RealSense D435 on a tripod, the tag on the end-effector
indices: [1, 2, 3, 4, 5, 6, 7, 8]
images: franka_image-{i}.png
robot_poses:
  format: visp_pose_vector     # vpPoseVector YAML: tx ty tz (m), theta-u (rad)
  files: franka_pose_rPe_{i}.yaml
  unit: m
  transform: base_H_tool       # rMe: the end-effector in the robot base
camera:
  format: visp_xml             # RealSense factory intrinsics, no distortion (see the note)
  file: franka_camera.xml
target:                        # apriltag-data.txt: "36h11 Ariltag / size: 0.048 m" (black square side);
  kind: apriltag               # the id is only in SOURCE.md: one tag, id 10, in every image
  family: 36h11
  id: 10
  size: 0.048
  unit: m
notes:
- "camera: RealSense factory intrinsics of franka_camera.xml (no distortion); the tutorial's run used ViSP-calibrated
  ones with distortion (px 601.067, py 602.419, u0 321.392, v0 236.803, kud 0.0566370; SOURCE.md), not in the folder"
