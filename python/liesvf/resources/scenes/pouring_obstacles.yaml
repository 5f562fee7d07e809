# Obstacles across the SE(3) pouring demonstrations' paths (world frame of urdf/kuka_lwr4.urdf's task, metres):
# the demonstrations start around (0.57, -0.11, 1.15) (spread ~0.17 m) and end at (0.43, -0.15, 1.12).
# docs/composition.md; benchmarks/avoidance_audit.py audits the demo's field with it.
obstacles:
  - {type: sphere, center: [0.56, -0.02, 1.17], radius: 0.04}
  - {type: box, center: [0.60, -0.32, 1.12], half_extents: [0.03, 0.05, 0.08], rpy: [0, 0, 0.4]}
  - {type: plane, point: [0, 0, 0.85], normal: [0, 0, 1]}   # a table below every demonstration
margin: 0.02
