robot: planar3
dof: 3
m: 4
criteria: [naturalness, similarity, closeness, predictability]
joint_names: [shoulder, elbow, wrist]
created: {command: python scripts/make_dataset.py --robot planar3 --out datasets/planar3_sim --seed 0 --calibrate --overwrite,
  seed: 0, date: '2026-12-22'}
simulated: true
questions:
  generator: metriclearn.questions.generator.generate
  seed: 0
  n_contraction: 18
  n_expansion: 18
  settings:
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
ground_truth:
  simulator: metriclearn.simulation.simulate.simulate_responses
  seed: 9
  participants: 23
  beta:
    naturalness: {contraction: 1.5, expansion: 2.5}
    similarity: {contraction: 2.0, expansion: 2.0}
    closeness: {contraction: 0.35, expansion: 2.5}
    predictability: {contraction: 0.75, expansion: 1.5}
  lapse: 0.05
  normalisation: every metric scaled to unit Frobenius norm
  variation:
    cost_log_sd: 0.25
    correlation_df: 50
    euclidean_share:
      naturalness: {contraction: 0.6, expansion: 0.5}
      similarity: {contraction: 0.5, expansion: 0.4}
      closeness: {contraction: 0.5, expansion: 0.5}
      predictability: {contraction: 0.7, expansion: 0.8}
  euclidean_minded:
    naturalness:
      contraction: [p04, p06, p09, p11, p12, p13, p14, p15, p16, p17, p18, p20, p21, p22]
      expansion: [p01, p02, p04, p05, p06, p09, p11, p12, p13, p14, p16, p21]
    similarity:
      contraction: [p02, p03, p05, p10, p11, p15, p16, p17, p19, p20, p22, p23]
      expansion: [p04, p06, p10, p11, p15, p16, p18, p19, p21]
    closeness:
      contraction: [p01, p04, p05, p08, p10, p11, p13, p15, p16, p18, p19, p22]
      expansion: [p02, p03, p05, p08, p09, p10, p11, p14, p17, p18, p20, p23]
    predictability:
      contraction: [p01, p02, p04, p06, p07, p08, p09, p11, p12, p13, p15, p16, p17, p18, p19, p23]
      expansion: [p01, p02, p03, p04, p05, p06, p07, p08, p09, p10, p13, p14, p16, p18, p19, p21, p22, p23]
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
        stated_min_eigenvalue: 0.010000000000000075
        metric:
        - [0.3168589439635108, 0.22405310795620675, 0.31369035452387567]
        - [0.22405310795620675, 0.6337178879270217, 0.22405310795620675]
        - [0.31369035452387567, 0.22405310795620675, 0.3168589439635108]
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
        stated_min_eigenvalue: 0.43270484967614636
        metric:
        - [0.413360799774556, 0.17537413475836994, -0.07307255614932082]
        - [0.17537413475836994, 0.8267215995491122, 0.12400823993236681]
        - [-0.07307255614932082, 0.12400823993236681, 0.20668039988727804]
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
        stated_min_eigenvalue: 0.010000000000000075
        metric:
        - [0.3168589439635108, 0.22405310795620675, 0.31369035452387567]
        - [0.22405310795620675, 0.6337178879270217, 0.22405310795620675]
        - [0.31369035452387567, 0.22405310795620675, 0.3168589439635108]
      expansion:
        paper: 'expansion similarity/closeness: shoulder-elbow ~.97, shoulder-wrist ~.4, elbow-wrist negligible, cheap shoulder
          (by an order of magnitude)'
        costs: [0.1, 1.0, 1.0]
        stated_correlations:
        - [1.0, 0.97, 0.4]
        - [0.97, 1.0, 0.0]
        - [0.4, 0.0, 1.0]
        correlations:
        - [1.0, 0.9249791321472862, 0.382032607175804]
        - [0.9249791321472862, 1.0, 0.016592551517600085]
        - [0.382032607175804, 0.016592551517600085, 1.0]
        repaired: true
        stated_min_eigenvalue: -0.04923781860929832
        metric:
        - [0.06725423019368199, 0.19672137036338988, 0.0812493767644867]
        - [0.19672137036338988, 0.6725423019368197, 0.011159192792652034]
        - [0.0812493767644867, 0.011159192792652034, 0.6725423019368197]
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
        stated_min_eigenvalue: 0.010000000000000075
        metric:
        - [0.3168589439635108, 0.22405310795620675, 0.31369035452387567]
        - [0.22405310795620675, 0.6337178879270217, 0.22405310795620675]
        - [0.31369035452387567, 0.22405310795620675, 0.3168589439635108]
      expansion:
        paper: 'expansion similarity/closeness: shoulder-elbow ~.97, shoulder-wrist ~.4, elbow-wrist negligible, cheap shoulder
          (by an order of magnitude)'
        costs: [0.1, 1.0, 1.0]
        stated_correlations:
        - [1.0, 0.97, 0.4]
        - [0.97, 1.0, 0.0]
        - [0.4, 0.0, 1.0]
        correlations:
        - [1.0, 0.9249791321472862, 0.382032607175804]
        - [0.9249791321472862, 1.0, 0.016592551517600085]
        - [0.382032607175804, 0.016592551517600085, 1.0]
        repaired: true
        stated_min_eigenvalue: -0.04923781860929832
        metric:
        - [0.06725423019368199, 0.19672137036338988, 0.0812493767644867]
        - [0.19672137036338988, 0.6725423019368197, 0.011159192792652034]
        - [0.0812493767644867, 0.011159192792652034, 0.6725423019368197]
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
        stated_min_eigenvalue: 0.010000000000000075
        metric:
        - [0.3168589439635108, 0.22405310795620675, 0.31369035452387567]
        - [0.22405310795620675, 0.6337178879270217, 0.22405310795620675]
        - [0.31369035452387567, 0.22405310795620675, 0.3168589439635108]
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
        - [0.36196501234304096, 0.3583270806920513, -0.16636614460702384]
        - [0.3583270806920513, 0.7239300246860821, 0.0]
        - [-0.16636614460702384, 0.0, 0.18098250617152054]
  calibration:
    procedure: metriclearn.simulation.calibration.calibrate
    targets: metriclearn.simulation.paper_tables.PAPER_KL
    tolerance: 0.3
    studies: 16
    seed: 0
    prior_weight: 0.005
    grid:
      betas: [0.25, 0.35, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0]
      shares: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    cells:
      naturalness:
        contraction: {beta: 1.5, euclidean_share: 0.6, target_euclidean: 8.531006144, target_learned: 2.090473224, euclidean: 8.886439664414667,
          learned: 2.2077885160344906, euclidean_se: 0.1644514212909144, learned_se: 0.10146451501016165}
        expansion: {beta: 2.5, euclidean_share: 0.5, target_euclidean: 3.840278556, target_learned: 1.900694689, euclidean: 3.6364215137931373,
          learned: 1.794730289029372, euclidean_se: 0.14223825235266027, learned_se: 0.06524973828538058}
      similarity:
        contraction: {beta: 2.0, euclidean_share: 0.5, target_euclidean: 12.0261777, target_learned: 2.520342637, euclidean: 11.846302859070143,
          learned: 2.50808954556416, euclidean_se: 0.21470153068296363, learned_se: 0.08693926252568945}
        expansion: {beta: 2.0, euclidean_share: 0.4, target_euclidean: 2.666917419, target_learned: 1.664360558, euclidean: 2.7743782202184812,
          learned: 1.6696771222653424, euclidean_se: 0.10714053579531745, learned_se: 0.08678772961695526}
      closeness:
        contraction: {beta: 0.35, euclidean_share: 0.5, target_euclidean: 13.22421051, target_learned: 2.141058327, euclidean: 13.427893307794896,
          learned: 2.0570810876708854, euclidean_se: 0.4554890239966533, learned_se: 0.12064716058218422}
        expansion: {beta: 2.5, euclidean_share: 0.5, target_euclidean: 2.699116968, target_learned: 1.968807375, euclidean: 2.903767654608151,
          learned: 2.0708048140408257, euclidean_se: 0.09863274522239235, learned_se: 0.10780796622265745}
      predictability:
        contraction: {beta: 0.75, euclidean_share: 0.7, target_euclidean: 6.767907939, target_learned: 1.594664342, euclidean: 7.093147795418336,
          learned: 1.867260233644513, euclidean_se: 0.15628749548740106, learned_se: 0.05515364288088817}
        expansion: {beta: 1.5, euclidean_share: 0.8, target_euclidean: 2.320071361, target_learned: 1.66843745, euclidean: 2.578604278430184,
          learned: 1.5790292814443538, euclidean_se: 0.12561309823109562, learned_se: 0.08175453370726268}
    answer_seeds_tried: 9
