# graphcal data-set manifest (docs/datasets.md) for ../shared/data/tabb_rwhe_dataset1:
#   graphcal calibrate ../shared/data/tabb_rwhe_dataset1 --manifest examples/datasets/tabb_rwhe_dataset1.yaml
# Tabb and Ahmad Yousef's robot-world hand-eye Dataset 1, as OpenCV's test data ships it (88 pose pairs, mm). Facts
# from the set's SOURCE.md. The folder's layout (cali.txt + robot_cali.txt) also loads without this manifest.
graphcal_dataset: 1
name: tabb_rwhe_dataset1
setup: moving                  # the camera rides on the gripper (A X = Z B with B = gripper <- base)
robot_poses:
  format: tabb_4x4             # robot_cali.txt: N, then N 4x4 matrices
  file: robot_cali.txt
  unit: mm
  transform: tool_H_base       # Tabb's B_i: the base in the gripper frame ("the inverse of some other works")
target_poses:
  format: tabb_cali            # cali.txt: per image K, R, t, dist
  file: cali.txt
  unit: mm
  transform: cam_H_target      # Tabb's A_i: the chessboard (world) in the camera
notes:
- "setup 'moving': Tabb's camera rides on the gripper (A X = Z B with B = gripper <- base)"
