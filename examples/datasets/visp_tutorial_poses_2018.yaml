# graphcal data-set manifest (docs/datasets.md) for ../shared/data/visp_tutorial_poses_2018:
#   graphcal calibrate ../shared/data/visp_tutorial_poses_2018 --manifest examples/datasets/visp_tutorial_poses_2018.yaml
# ViSP's 2018 hand-eye tutorial pose pairs (github.com/lagadic/visp, commit 88ecd2e7, tutorial/calibration/;
# GPL-2.0-or-later, held-out test data). No images: the cMo were computed upstream. Facts from the set's SOURCE.md.
# The folder's layout alone (pose_fPe_N.yaml + pose_cPo_N.yaml) also loads without this manifest, but without the
# published reference.
graphcal_dataset: 1
name: visp_tutorial_poses_2018
setup: moving                  # eye-in-hand (tutorial-hand-eye-calibration computes eMc)
indices: [1, 2, 3, 4, 5, 6, 7, 8]
robot_poses:
  format: visp_pose_vector     # vpPoseVector YAML: tx ty tz (m), theta-u (rad)
  files: pose_fPe_{i}.yaml
  unit: m
  transform: base_H_tool       # fMe: the end-effector in the robot base
target_poses:
  format: visp_pose_vector
  files: pose_cPo_{i}.yaml
  unit: m
  transform: cam_H_target      # cMo: the chessboard in the camera
reference:                     # SOURCE.md "Reference result": eMc of the tutorial text (tutorial-hand-eye-calibration)
  tool_H_cam:
    matrix:
    - [-0.005742676471, -0.9978489581, -0.06530297456, 0.05345567035]
    - [0.9993569641, -0.003415469108, -0.03569303616, -0.009516983454]
    - [0.03539321866, -0.06546595596, 0.9972269194, -0.04510223842]
    - [0, 0, 0, 1]
    unit: m
  source: ViSP tutorial-calibration-extrinsic.dox (commit 88ecd2e7), eMc of tutorial-hand-eye-calibration
