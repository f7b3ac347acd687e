# Recovery and power: plant a metric, simulate studies of N participants answering Q generated questions (the
# dataset's recorded simulation settings), fit, and report alignment, scaled error and claim recovery with 95%
# intervals over the replicates (recovery.csv, recovery.png), and the participants needed for alignment 0.95 and
# 0.99 at at_questions. Needs task=contraction or task=expansion. Also: python scripts/power.py.
name: recovery
planted: ground_truth     # the dataset's population metric for criterion and task, or a d x d matrix [[...], ...]
families: [full, diagonal]  # fitted to every simulated study; [] fits the metric group's family; mixture: each
                          # study's participants fitted by a mixture of components, its free metric scored
                          # (metric=mixture puts mixture first, these single models beside it)
components: null          # the mixture's (with mixture among families): null: [full, euclidean], or metric=mixture's
restarts: 2               # the mixture's seeded EM restarts per simulated study (not metric.restarts: many studies)
lapse: null               # the mixture's lapse per component (true/false; not the simulation's, below); null: metric.lapse with metric=mixture, else false
participants: [5, 10, 20, 50, 100, 200, 500, 1000]
questions: [18, 36, 72, 200]
replicates: 20            # simulated studies per cell (docs/evaluation.md's numbers: 50)
at_questions: 36          # where "participants needed" is read (one of questions)
claims: []                # more claims (true of the planted metric) whose recovery is reported
simulation:               # null: as the dataset's metadata.yaml records it (beta and euclidean_share for the criterion and task)
  beta: null
  lapse: null
  cost_log_sd: null
  correlation_df: null    # an integer, none (no correlation variation) or null
  euclidean_share: null   # share of participants judging by the Euclidean metric, in [0, 1]
