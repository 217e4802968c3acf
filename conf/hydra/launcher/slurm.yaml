# A Slurm preset of Hydra's submitit launcher (pip install -e '.[cluster]'); the recipe is
# docs/cluster.md. One array task per (config, seed) job, one core each by default:
#   python -m gne.run hydra/launcher=slurm hydra.launcher.partition=cpu \
#       'threads=${hydra:launcher.cpus_per_task}' tracking.uri=http://TRACKING-HOST:5050 -m seed=0-9
# A job that reaches timeout_min gets SIGUSR2 signal_delay_s before the end; submitit
# requeues it (at most max_num_timeout times) and the requeued job resumes its run from
# the last finished episode. A cancelled job (scancel) ends its run KILLED and is listed
# with the sweep's failed jobs; the same command resumes it (docs/cluster.md, section 9).
defaults:
  - submitit_slurm
  - _self_

# Hydra's SlurmLauncher, waiting for every job: one without a result is a failed job
_target_: hydra_plugins.gne_launcher.SlurmLauncher
partition: null          # null: the cluster's default partition
timeout_min: 240         # per job and per requeue; a longer run continues after requeue
cpus_per_task: 1         # torch threads: pass threads='${hydra:launcher.cpus_per_task}'
mem_gb: 4
array_parallelism: 64    # jobs of the sweep running at once
max_num_timeout: 30      # requeues on timeout (30 x 4 h: a week-long run)
signal_delay_s: 120
additional_parameters: {}
setup: null              # e.g. ["source ~/venvs/gne/bin/activate"]
