"""gne's Slurm launcher as the Hydra plugin ``hydra/launcher=slurm`` names (Hydra takes
launchers from the ``hydra_plugins`` namespace only); the code is :mod:`gne.launcher`.
Without hydra-submitit-launcher (``pip install -e '.[cluster]'``) it defines nothing, so
that Hydra's plugin scan stays quiet."""
try:
    from gne.launcher import SlurmLauncher as _GneSlurmLauncher
except ModuleNotFoundError as err:  # the cluster extra is not installed
    if not (err.name or "").startswith(("hydra_plugins.hydra_submitit_launcher", "submitit")):
        raise
else:
    class SlurmLauncher(_GneSlurmLauncher):
        """:class:`gne.launcher.SlurmLauncher` (Hydra's, waiting for every job)."""
