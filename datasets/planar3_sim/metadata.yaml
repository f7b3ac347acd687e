robot: planar3
dof: 3
m: 4
criteria: [naturalness, similarity, closeness, predictability]
joint_names: [shoulder, elbow, wrist]
created: {command: python scripts/make_dataset.py --robot planar3 --out datasets/planar3_sim --seed 0 --overwrite, seed: 0,
  date: '2026-12-15'}
simulated: true
questions:
  generator: metriclearn.queries.generate
  seed: 0
  n_contraction: 18
  n_expansion: 18
  settings:
    elbow: 1
    wrist: 2
    sampler: curve
    samples: 3600
    ik_iterations: 100
    duplicate_tol: 0.001
    min_gap: 0.1
    reach_margin: 0.05
    start_band: [0.4, 0.95]
    contraction_within: 0.6
    expansion_beyond: 0.75
    floor: false
ground_truth:
  simulator: metriclearn.simulate.simulate_responses
  seed: 1
  participants: 23
  beta: 1.0
  lapse: 0.05
  normalisation: every metric scaled to unit Frobenius norm
  variation: {cost_log_sd: 0.25, correlation_df: 50}
  cost_levels: {neutral: 1.0, expensive: 2.0, cheap: 0.5, very_cheap: 0.1}
  eigenvalue_floor: 0.005
  populations:
    naturalness:
      contraction:
        paper: 'contraction, all criteria: expensive elbow; shoulder-wrist ~.99; shoulder-elbow and elbow-wrist ~.50'
        costs: [1.0, 2.0, 1.0]
        stated_correlations:
        - [1.0, 0.5, 0.99]
        - [0.5, 1.0, 0.5]
        - [0.99, 0.5, 1.0]
        correlations:
        - [1.0, 0.5, 0.99]
        - [0.5, 1.0, 0.5]
        - [0.99, 0.5, 1.0]
        repaired: false
        stated_min_eigenvalue: 0.010000000000000184
        metric:
        - [0.3168589439635109, 0.22405310795620678, 0.3136903545238757]
        - [0.22405310795620678, 0.6337178879270216, 0.22405310795620678]
        - [0.3136903545238757, 0.22405310795620678, 0.3168589439635109]
      expansion:
        paper: 'expansion naturalness: shoulder-elbow ~.3, elbow-wrist ~.3, shoulder-wrist ~-.25; expensive elbow, neutral
          shoulder, cheap wrist'
        costs: [1.0, 2.0, 0.5]
        stated_correlations:
        - [1.0, 0.3, -0.25]
        - [0.3, 1.0, 0.3]
        - [-0.25, 0.3, 1.0]
        correlations:
        - [1.0, 0.3, -0.25]
        - [0.3, 1.0, 0.3]
        - [-0.25, 0.3, 1.0]
        repaired: false
        stated_min_eigenvalue: 0.4327048496761465
        metric:
        - [0.4133607997745561, 0.17537413475836997, -0.07307255614932082]
        - [0.17537413475836997, 0.826721599549112, 0.1240082399323668]
        - [-0.07307255614932082, 0.1240082399323668, 0.206680399887278]
    similarity:
      contraction:
        paper: 'contraction, all criteria: expensive elbow; shoulder-wrist ~.99; shoulder-elbow and elbow-wrist ~.50'
        costs: [1.0, 2.0, 1.0]
        stated_correlations:
        - [1.0, 0.5, 0.99]
        - [0.5, 1.0, 0.5]
        - [0.99, 0.5, 1.0]
        correlations:
        - [1.0, 0.5, 0.99]
        - [0.5, 1.0, 0.5]
        - [0.99, 0.5, 1.0]
        repaired: false
        stated_min_eigenvalue: 0.010000000000000184
        metric:
        - [0.3168589439635109, 0.22405310795620678, 0.3136903545238757]
        - [0.22405310795620678, 0.6337178879270216, 0.22405310795620678]
        - [0.3136903545238757, 0.22405310795620678, 0.3168589439635109]
      expansion:
        paper: 'expansion similarity/closeness: shoulder-elbow ~.97, shoulder-wrist ~.4, elbow-wrist negligible, cheap shoulder
          (by an order of magnitude)'
        costs: [0.1, 1.0, 1.0]
        stated_correlations:
        - [1.0, 0.97, 0.4]
        - [0.97, 1.0, 0.0]
        - [0.4, 0.0, 1.0]
        correlations:
        - [1.0, 0.924979132147286, 0.38203260717580406]
        - [0.924979132147286, 1.0, 0.016592551517600095]
        - [0.38203260717580406, 0.016592551517600095, 1.0]
        repaired: true
        stated_min_eigenvalue: -0.04923781860929832
        metric:
        - [0.06725423019368199, 0.19672137036338982, 0.0812493767644867]
        - [0.19672137036338982, 0.6725423019368197, 0.011159192792652041]
        - [0.0812493767644867, 0.011159192792652041, 0.6725423019368197]
    closeness:
      contraction:
        paper: 'contraction, all criteria: expensive elbow; shoulder-wrist ~.99; shoulder-elbow and elbow-wrist ~.50'
        costs: [1.0, 2.0, 1.0]
        stated_correlations:
        - [1.0, 0.5, 0.99]
        - [0.5, 1.0, 0.5]
        - [0.99, 0.5, 1.0]
        correlations:
        - [1.0, 0.5, 0.99]
        - [0.5, 1.0, 0.5]
        - [0.99, 0.5, 1.0]
        repaired: false
        stated_min_eigenvalue: 0.010000000000000184
        metric:
        - [0.3168589439635109, 0.22405310795620678, 0.3136903545238757]
        - [0.22405310795620678, 0.6337178879270216, 0.22405310795620678]
        - [0.3136903545238757, 0.22405310795620678, 0.3168589439635109]
      expansion:
        paper: 'expansion similarity/closeness: shoulder-elbow ~.97, shoulder-wrist ~.4, elbow-wrist negligible, cheap shoulder
          (by an order of magnitude)'
        costs: [0.1, 1.0, 1.0]
        stated_correlations:
        - [1.0, 0.97, 0.4]
        - [0.97, 1.0, 0.0]
        - [0.4, 0.0, 1.0]
        correlations:
        - [1.0, 0.924979132147286, 0.38203260717580406]
        - [0.924979132147286, 1.0, 0.016592551517600095]
        - [0.38203260717580406, 0.016592551517600095, 1.0]
        repaired: true
        stated_min_eigenvalue: -0.04923781860929832
        metric:
        - [0.06725423019368199, 0.19672137036338982, 0.0812493767644867]
        - [0.19672137036338982, 0.6725423019368197, 0.011159192792652041]
        - [0.0812493767644867, 0.011159192792652041, 0.6725423019368197]
    predictability:
      contraction:
        paper: 'contraction, all criteria: expensive elbow; shoulder-wrist ~.99; shoulder-elbow and elbow-wrist ~.50'
        costs: [1.0, 2.0, 1.0]
        stated_correlations:
        - [1.0, 0.5, 0.99]
        - [0.5, 1.0, 0.5]
        - [0.99, 0.5, 1.0]
        correlations:
        - [1.0, 0.5, 0.99]
        - [0.5, 1.0, 0.5]
        - [0.99, 0.5, 1.0]
        repaired: false
        stated_min_eigenvalue: 0.010000000000000184
        metric:
        - [0.3168589439635109, 0.22405310795620678, 0.3136903545238757]
        - [0.22405310795620678, 0.6337178879270216, 0.22405310795620678]
        - [0.3136903545238757, 0.22405310795620678, 0.3168589439635109]
      expansion:
        paper: 'expansion predictability: shoulder-elbow ~.70, shoulder-wrist ~-.65 (elbow-wrist not stated: 0); expensive
          elbow, neutral shoulder, cheap wrist'
        costs: [1.0, 2.0, 0.5]
        stated_correlations:
        - [1.0, 0.7, -0.65]
        - [0.7, 1.0, 0.0]
        - [-0.65, 0.0, 1.0]
        correlations:
        - [1.0, 0.7, -0.65]
        - [0.7, 1.0, 0.0]
        - [-0.65, 0.0, 1.0]
        repaired: false
        stated_min_eigenvalue: 0.04475134127286012
        metric:
        - [0.3619650123430411, 0.35832708069205144, -0.1663661446070239]
        - [0.35832708069205144, 0.7239300246860821, 0.0]
        - [-0.1663661446070239, 0.0, 0.18098250617152054]
