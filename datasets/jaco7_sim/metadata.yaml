scene:
  name: bookshelf
  floor: true
  obstacles:
  - box:
      name: shelf bottom
      center: [0.7749999999999999, 0.0, 0.03]
      half_extents: [0.175, 0.3, 0.03]
  - box:
      name: shelf board 1
      center: [0.7749999999999999, 0.0, 0.4]
      half_extents: [0.175, 0.3, 0.01]
  - box:
      name: shelf board 2
      center: [0.7749999999999999, 0.0, 0.76]
      half_extents: [0.175, 0.3, 0.01]
  - box:
      name: shelf side left
      center: [0.7749999999999999, -0.31, 0.45]
      half_extents: [0.175, 0.01, 0.45]
  - box:
      name: shelf side right
      center: [0.7749999999999999, 0.31, 0.45]
      half_extents: [0.175, 0.01, 0.45]
  - box:
      name: shelf back
      center: [0.96, 0.0, 0.45]
      half_extents: [0.01, 0.32, 0.45]
  targets:
  - [0.68, -0.2, 0.22]
  - [0.68, 0.0, 0.22]
  - [0.68, 0.2, 0.22]
  - [0.68, -0.2, 0.58]
  - [0.68, 0.0, 0.58]
  - [0.68, 0.2, 0.58]
robot: jaco7
dof: 7
m: 4
criteria: [naturalness, similarity, closeness, predictability]
joint_names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6, joint_7]
created: {command: python scripts/make_dataset.py --robot jaco7 --out datasets/jaco7_sim --seed 0 --calibrate --scene bookshelf
    --overwrite, seed: 0, date: '2026-12-22'}
simulated: true
questions:
  generator: metriclearn.questions.generator.generate
  seed: 0
  n_contraction: 18
  n_expansion: 18
  settings:
    wrist: 5
    sampler: ik
    samples: 256
    ik_iterations: 100
    duplicate_tol: 0.001
    min_gap: 0.1
    reach_margin: 0.05
    start_band: [0.3, 0.9]
    contraction_within: 0.5
    expansion_beyond: 0.65
ground_truth:
  simulator: metriclearn.simulation.simulate.simulate_responses
  seed: 9
  participants: 20
  beta:
    naturalness: {contraction: 6.0, expansion: 2.5}
    similarity: {contraction: 4.0, expansion: 0.35}
    closeness: {contraction: 4.0, expansion: 0.35}
    predictability: {contraction: 5.0, expansion: 0.35}
  lapse: 0.05
  normalisation: every metric scaled to unit Frobenius norm
  variation:
    cost_log_sd: 0.25
    correlation_df: null
    euclidean_share:
      naturalness: {contraction: 0.4, expansion: 0.0}
      similarity: {contraction: 0.2, expansion: 0.8}
      closeness: {contraction: 0.1, expansion: 0.6}
      predictability: {contraction: 0.2, expansion: 0.8}
  euclidean_minded:
    naturalness:
      contraction: [p01, p04, p07, p09, p13, p14, p16, p17]
      expansion: []
    similarity:
      contraction: [p03, p07, p17, p19]
      expansion: [p01, p02, p03, p04, p06, p07, p09, p10, p11, p12, p13, p15, p17, p18, p19, p20]
    closeness:
      contraction: [p06, p09]
      expansion: [p01, p06, p07, p08, p10, p12, p13, p14, p15, p16, p17, p19]
    predictability:
      contraction: [p03, p04, p05, p19]
      expansion: [p01, p02, p03, p04, p05, p06, p08, p09, p10, p12, p13, p14, p16, p17, p18, p20]
  cost_levels: {neutral: 1.0, expensive: 2.0, cheap: 0.5, very_cheap: 0.1}
  eigenvalue_floor: 0.005
  populations:
    naturalness:
      contraction:
        paper: 'contraction, all criteria (diagonal): expensive shoulder pitch (1) and shoulder yaw (2)'
        costs: [1.0, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0]
        stated_correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        repaired: false
        stated_min_eigenvalue: 1.0
        metric:
        - [0.2773500981126145, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.5547001962252291, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.5547001962252291, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.2773500981126145, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.2773500981126145, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.2773500981126145, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2773500981126145]
      expansion:
        paper: 'expansion, all criteria (diagonal): expensive elbow (3); very cheap shoulder roll (0), shoulder yaw (2), wrist
          roll (4)'
        costs: [0.1, 1.0, 0.1, 2.0, 0.1, 1.0, 1.0]
        stated_correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        repaired: false
        stated_min_eigenvalue: 1.0
        metric:
        - [0.03771571432023571, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.3771571432023571, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.03771571432023571, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.7543142864047143, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.03771571432023571, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.3771571432023571, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3771571432023571]
    similarity:
      contraction:
        paper: 'contraction, all criteria (diagonal): expensive shoulder pitch (1) and shoulder yaw (2)'
        costs: [1.0, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0]
        stated_correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        repaired: false
        stated_min_eigenvalue: 1.0
        metric:
        - [0.2773500981126145, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.5547001962252291, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.5547001962252291, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.2773500981126145, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.2773500981126145, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.2773500981126145, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2773500981126145]
      expansion:
        paper: 'expansion, all criteria (diagonal): expensive elbow (3); very cheap shoulder roll (0), shoulder yaw (2), wrist
          roll (4)'
        costs: [0.1, 1.0, 0.1, 2.0, 0.1, 1.0, 1.0]
        stated_correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        repaired: false
        stated_min_eigenvalue: 1.0
        metric:
        - [0.03771571432023571, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.3771571432023571, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.03771571432023571, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.7543142864047143, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.03771571432023571, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.3771571432023571, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3771571432023571]
    closeness:
      contraction:
        paper: 'contraction, all criteria (diagonal): expensive shoulder pitch (1) and shoulder yaw (2)'
        costs: [1.0, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0]
        stated_correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        repaired: false
        stated_min_eigenvalue: 1.0
        metric:
        - [0.2773500981126145, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.5547001962252291, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.5547001962252291, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.2773500981126145, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.2773500981126145, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.2773500981126145, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2773500981126145]
      expansion:
        paper: 'expansion, all criteria (diagonal): expensive elbow (3); very cheap shoulder roll (0), shoulder yaw (2), wrist
          roll (4)'
        costs: [0.1, 1.0, 0.1, 2.0, 0.1, 1.0, 1.0]
        stated_correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        repaired: false
        stated_min_eigenvalue: 1.0
        metric:
        - [0.03771571432023571, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.3771571432023571, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.03771571432023571, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.7543142864047143, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.03771571432023571, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.3771571432023571, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3771571432023571]
    predictability:
      contraction:
        paper: 'contraction, all criteria (diagonal): expensive shoulder pitch (1) and shoulder yaw (2)'
        costs: [1.0, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0]
        stated_correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        repaired: false
        stated_min_eigenvalue: 1.0
        metric:
        - [0.2773500981126145, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.5547001962252291, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.5547001962252291, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.2773500981126145, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.2773500981126145, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.2773500981126145, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2773500981126145]
      expansion:
        paper: 'expansion, all criteria (diagonal): expensive elbow (3); very cheap shoulder roll (0), shoulder yaw (2), wrist
          roll (4)'
        costs: [0.1, 1.0, 0.1, 2.0, 0.1, 1.0, 1.0]
        stated_correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        correlations:
        - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
        repaired: false
        stated_min_eigenvalue: 1.0
        metric:
        - [0.03771571432023571, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.3771571432023571, 0.0, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.03771571432023571, 0.0, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.7543142864047143, 0.0, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.03771571432023571, 0.0, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.3771571432023571, 0.0]
        - [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3771571432023571]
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
        contraction: {beta: 6.0, euclidean_share: 0.4, target_euclidean: 5.0758441747, target_learned: 3.5453962573, euclidean: 4.63714274866925,
          learned: 3.3951310393414715, euclidean_se: 0.18064844092028348, learned_se: 0.12256773440759443}
        expansion: {beta: 2.5, euclidean_share: 0.0, target_euclidean: 11.26325615, target_learned: 2.2152094803, euclidean: 11.750560950848204,
          learned: 2.2405087983889462, euclidean_se: 0.2043503765631693, learned_se: 0.08036081739840521}
      similarity:
        contraction: {beta: 4.0, euclidean_share: 0.2, target_euclidean: 4.7339982443, target_learned: 2.6521939985, euclidean: 4.876634551173341,
          learned: 2.6086619468304995, euclidean_se: 0.1560225161083453, learned_se: 0.10466809706234895}
        expansion: {beta: 0.35, euclidean_share: 0.8, target_euclidean: 12.05742235, target_learned: 2.7618380878, euclidean: 11.285218521282037,
          learned: 2.7218681449515136, euclidean_se: 0.3642508445983345, learned_se: 0.12892589832985216}
      closeness:
        contraction: {beta: 4.0, euclidean_share: 0.1, target_euclidean: 5.6072539842, target_learned: 2.790643385, euclidean: 5.726817750132364,
          learned: 2.7441217133215665, euclidean_se: 0.23917909493725037, learned_se: 0.15773467812786376}
        expansion: {beta: 0.35, euclidean_share: 0.6, target_euclidean: 11.556934461, target_learned: 2.4291169369, euclidean: 11.870896060178818,
          learned: 2.4312904956905648, euclidean_se: 0.3524780242273952, learned_se: 0.11961219289900371}
      predictability:
        contraction: {beta: 5.0, euclidean_share: 0.2, target_euclidean: 4.8851149143, target_learned: 2.92711599519, euclidean: 5.041467075106943,
          learned: 2.9123094381481223, euclidean_se: 0.22053010727902364, learned_se: 0.14488526618377684}
        expansion: {beta: 0.35, euclidean_share: 0.8, target_euclidean: 11.49834256, target_learned: 3.2229499891, euclidean: 10.920980164449903,
          learned: 2.7812538382697305, euclidean_se: 0.3935202112453456, learned_se: 0.16968782293328766}
    answer_seeds_tried: 9
