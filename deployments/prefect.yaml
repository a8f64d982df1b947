# The study flows as Prefect deployments: parameters and schedules, no logic.
#
# One file, two ways to run it (both need a Prefect server; the ephemeral API
# of a plain `ccil diagnose` stops with its flow and runs no schedules):
#
#   ccil server                               # prefect server start on 127.0.0.1:4200
#   export PREFECT_API_URL=http://127.0.0.1:4200/api
#
#   ccil serve                                # a) serve every deployment from this process
#   python deployments/serve.py               #    (the same)
#
#   prefect work-pool create ccil --type process                     # b) a work pool and a worker
#   prefect --no-prompt deploy --all --prefect-file deployments/prefect.yaml
#   prefect worker start --pool ccil
#
# Run either from the checkout's root: entrypoints are paths relative to it.
# `ccil serve --out DIR --experts DIR` fills in the results root and the
# experts folder of every deployment (default: $CCIL_RESULTS or ./results, and
# experts/ of this checkout); `--cron EXPR` moves every sweep's schedule,
# `--paused` serves them with schedules paused, `--only NAME` serves a subset.
# Trigger a run from the UI (http://127.0.0.1:4200) or with
#   prefect deployment run 'diagnosis/diagnosis' -p env=hopper
# (FLOW/DEPLOYMENT: every flow/deployment name is listed in the README, section "Prefect UI")

name: causal-confusion
prefect-version: 3.9.4

deployments:
  # --- triggered by hand: one per study flow, the thesis protocol as defaults -----
  - name: demo
    description: "What `make demo` runs: the MountainCar diagnosis and the intervention study that fixes it, as two subflows."
    entrypoint: flows/demo.py:demo_flow
    tags: [study, demo]
    parameters:
      task_runner: threads
    work_pool: {name: ccil}

  - name: diagnosis
    description: "Behavioural cloning, original vs confounded state, per dataset size and seed (thesis Fig 3.3)."
    entrypoint: flows/diagnosis.py:diagnosis_flow
    tags: [study, diagnosis]
    parameters:
      env: mountaincar
      sizes: [300, 1000, 3000]
      seeds: 5
      start: standard
      n_eval_episodes: 50
    work_pool: {name: ccil}

  - name: confusing-mdp
    description: "The confusing MDP of chapter 2, every imitator on a grid, solved exactly (Fig 2.5, 2.6)."
    entrypoint: flows/mdp.py:confusing_mdp_flow
    tags: [study, confusing-mdp]
    parameters:
      resolution: 101
      half_range: 10.0
    work_pool: {name: ccil}

  - name: mutual-information
    description: "Mutual information of each confounded state variable with the expert's action (Table 4.1)."
    entrypoint: flows/mutual_information.py:mutual_information_flow
    tags: [study, mutual-information]
    parameters:
      env: mountaincar
      n_samples: 10000
      k: 3
    work_pool: {name: ccil}

  - name: interventions
    description: "Targeted interventions on the confounded setting: policy execution, expert query, DAgger, dropout (Algorithms 1-3)."
    entrypoint: flows/intervention.py:intervention_flow
    tags: [study, interventions]
    parameters:
      env: mountaincar
      seeds: 5
      prior: uniform
      start: standard
      n_eval_episodes: 20
    work_pool: {name: ccil}

  - name: disc-interventions
    description: "disc-intervention: q(G) by variational causal discovery (eq. 4.2) as the searches' prior, 10 seeds."
    entrypoint: flows/intervention.py:intervention_flow
    tags: [study, interventions, discovery]
    parameters:
      env: mountaincar
      methods: [policy-execution, expert-query, dropout]
      seeds: 10
      prior: disc
      start: standard
      n_eval_episodes: 20
    work_pool: {name: ccil}

  - name: compare
    description: "Every method's reward, cost and recovered graph in one table, read from the stored Parquet tables."
    entrypoint: flows/compare.py:compare_flow
    tags: [study, compare]
    parameters:
      env: mountaincar
    work_pool: {name: ccil}

  # --- scheduled: a nightly sweep over dataset sizes per environment ---------------
  - name: nightly-sweep-mountaincar
    description: "Nightly diagnosis sweep over dataset sizes on MountainCar (the protocol of docs/protocols.md)."
    entrypoint: flows/diagnosis.py:diagnosis_flow
    tags: [sweep, diagnosis, mountaincar]
    parameters:
      env: mountaincar
      sizes: [100, 300, 1000, 3000]
      seeds: 7
      start: standard
      n_eval_episodes: 50
    schedules:
      - cron: "0 2 * * *"
        timezone: UTC
        active: true
    work_pool: {name: ccil}

  - name: nightly-sweep-hopper
    description: "Nightly diagnosis sweep over dataset sizes on Hopper (needs experts/hopper: `ccil expert train --env hopper`)."
    entrypoint: flows/diagnosis.py:diagnosis_flow
    tags: [sweep, diagnosis, hopper]
    parameters:
      env: hopper  # the default protocol (docs/protocols.md): frame skip 1, 2,000-step episodes
      sizes: [2000, 4000, 8000]
      seeds: 10
      start: standard
      demonstrator: greedy
      n_eval_episodes: 50
    schedules:
      - cron: "0 3 * * *"
        timezone: UTC
        active: true
    work_pool: {name: ccil}
