# One cell of the population grid per job (python -m dqn_btom.pipeline.population.cell_job), launched by
# dqn-btom-population through the grid's launcher: `-m cell.weather=a,b cell.seed=0,1,2 hydra/launcher=...`.
defaults:
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

grid: grids/population.yaml   # the population grid file
runs: runs/reproduce          # where its run folders are
cell:                         # one weather and seed (not `weather=`: that is the weather group)
  weather: clear_noon
  seed: 0
threads: 1                    # torch threads
force: false                  # evaluate even if this cell's record is up to date
seeds: null                   # the grid's seed list where not its file's (dqn-btom-population --seeds)

hydra:
  output_subdir: null
  job:
    chdir: false
  run:
    dir: .
  sweep:
    dir: ${runs}/cells
    subdir: ${cell.weather}-seed${cell.seed}
