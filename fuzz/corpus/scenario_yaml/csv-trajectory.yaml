name: csv-trajectory
duration_s: 2
controller: pid
trajectory:
  kind: csv
  file: traj.csv
  approach_s: 0
