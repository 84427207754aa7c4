# The paper's published tables, as data: what `python -m blinddex.tables` prints beside our numbers.
# For each table: the task, its rows in the paper's order (our variant name -> the paper's row label), the
# columns (eval.json metric, label, digits; `best: true` where the paper reports a best-seed value; `rows`
# limits a column to the rows the paper reports it for), the metric that picks the best seed, and the values
# (mean, std, best; null where the paper prints "-").
locomotion:
  caption: "Observation ablations for the locomotion policies (5 seeds, mean ± std), random impulse pushes active"
  rows: {imu_pe: "+IMU+PE", noimu_pe: "-IMU+PE", noimu_nope: "-IMU-PE"}
  best_by: null
  columns:
    - {metric: survival_pct, label: "Survival (%)", digits: 1}
    - {metric: lin_vel_err, label: "Lin Vel Err (m/s)", digits: 4}
    - {metric: estimator_err, label: "Estimator Error", digits: 4}
  paper:
    imu_pe: {survival_pct: [96.1, 0.5], lin_vel_err: [0.3370, 0.0040], estimator_err: [0.2121, 0.0211]}
    noimu_pe: {survival_pct: [90.4, 1.1], lin_vel_err: [0.3867, 0.0047], estimator_err: [0.3303, 0.0149]}
    noimu_nope: {survival_pct: [89.1, 1.1], lin_vel_err: [0.4408, 0.0150], estimator_err: [0.4056, 0.0034]}
football:
  caption: "Policy and estimator performance on the football task (5 seeds, mean ± std, and best seed)"
  rows: {privileged: "Privileged", distilled: "Distilled", blind_nose: "Blind-SE", blind_se: "Blind+SE"}
  best_by: success_pct
  columns:
    - {metric: success_pct, label: "Success (%)", digits: 1, best: true}
    - {metric: loc_err_cm, label: "Loc Error over Episode (cm)", digits: 2, best: true, rows: [blind_nose, blind_se]}
  paper:
    privileged: {success_pct: [99.8, 0.1, 99.9]}
    distilled: {success_pct: [31.2, 33.3, 67.7]}
    blind_nose: {success_pct: [92.9, 1.2, 94.3], loc_err_cm: [9.51, 1.11, 8.97]}
    blind_se: {success_pct: [86.5, 22.3, 99.3], loc_err_cm: [13.16, 6.95, 8.09]}
skateboard:
  caption: "Policy and estimator performance on the skateboard task (5 seeds, mean ± std, and best seed)"
  rows: {privileged: "Privileged", distilled: "Distilled", blind_nose: "Blind-SE", blind_se: "Blind+SE"}
  best_by: success_pct
  columns:
    - {metric: success_pct, label: "Success (%)", digits: 1, best: true}
    - {metric: pose_err, label: "Pose Error over Episode", digits: 4, best: true, rows: [blind_nose, blind_se]}
  paper:
    privileged: {success_pct: [28.1, 39.1, 95.9]}
    distilled: {success_pct: [8.2, 6.3, 18.2]}
    blind_nose: {success_pct: [88.2, 1.4, 89.3], pose_err: [0.1101, 0.0106, 0.1036]}
    blind_se: {success_pct: [89.7, 1.6, 91.8], pose_err: [0.0981, 0.0073, 0.0874]}
suitcase:
  caption: "Suitcase evaluation results aggregated over seeds (mean ± std, and best seed)"
  rows: {privileged: "Privileged", distilled: "Distilled", blind_nose: "Blind-VS-SE", blind_se: "Blind-VS+SE",
         blind_vs_nose: "Blind+VS-SE", blind_vs_se: "Blind+VS+SE"}
  best_by: success_pct
  columns:
    - {metric: success_pct, label: "Success (%)", digits: 1, best: true}
    - {metric: tipping_pct, label: "Tipping (%)", digits: 1, best: true}
    - {metric: se_err, label: "SE Error (full)", digits: 4, rows: [blind_nose, blind_se, blind_vs_nose, blind_vs_se]}
  paper:
    privileged: {success_pct: [95.5, 0.3, 95.9], tipping_pct: [5.6, 1.4, 3.6]}
    distilled: {success_pct: [34.6, 4.1, 40.3], tipping_pct: [77.4, 3.3, 72.3]}
    blind_nose: {success_pct: [83.5, 5.3, 86.3], tipping_pct: [22.5, 2.8, 22.3], se_err: [0.3197, 0.0373]}
    blind_se: {success_pct: [85.3, 1.9, 87.9], tipping_pct: [23.9, 2.9, 20.4], se_err: [0.3358, 0.0304]}
    blind_vs_nose: {success_pct: [88.3, 1.7, 89.9], tipping_pct: [18.8, 3.1, 19.7], se_err: [0.3089, 0.1177]}
    blind_vs_se: {success_pct: [85.1, 8.3, 90.3], tipping_pct: [17.9, 4.2, 17.1], se_err: [0.2380, 0.0319]}
