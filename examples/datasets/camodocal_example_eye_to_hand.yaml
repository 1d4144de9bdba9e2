# graphcal data-set manifest (docs/datasets.md) for ../shared/data/camodocal_example_eye_to_hand:
#   graphcal calibrate ../shared/data/camodocal_example_eye_to_hand --manifest examples/datasets/camodocal_example_eye_to_hand.yaml
# handeye_calib_camodocal's example (github.com/jhu-lcsr/handeye_calib_camodocal, commit e387f66f, example/;
# BSD-2-Clause): 42 noisy pose pairs, an AR tag on the end-effector and a fixed camera. Facts from the set's SOURCE.md.
graphcal_dataset: 1
name: camodocal_example_eye_to_hand
setup: stationary              # SOURCE.md: the marker on the end-effector, the camera static (the files do not say)
robot_poses:
  format: opencv_yaml          # TransformPairsInput.yml: OpenCV FileStorage, frameCount 42, T1_i and T2_i, metres
  file: TransformPairsInput.yml
  matrix: T1_{i}
  unit: m
  transform: base_H_tool       # tf base_link <- ee_link
target_poses:
  format: opencv_yaml
  file: TransformPairsInput.yml
  matrix: T2_{i}
  unit: m
  transform: cam_H_target      # tf camera_link <- ar_marker_0
notes:
- "T2 is camera_link <- ar_marker_0 (a ROS camera link, not necessarily the optical frame)"
- "CalibratedTransform.yml (camodocal's output) is not loaded as a reference: SOURCE.md keeps this set's reference
  outside the project"
