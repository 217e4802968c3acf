"""How a run shows in the MLflow UI: one experiment per system, names as the tables print
them, and paths stored relative to the project root.

Runs of experiment E are kept in ``E/<system>`` (:func:`system_experiment`), so one chart
holds one system's curves; tag ``gne.label`` names a run as the tables print it plus the
overrides that tell its config apart (:func:`label`), ``gne.overrides`` lists every override
that differs from the system's defaults; paths under the project root are stored relative to
it (:func:`portable`).
"""
from __future__ import annotations

import functools
import shlex
from pathlib import Path
from typing import Optional, Sequence

import yaml
from mlflow.tracking import MlflowClient

from gne.store.location import project_root, safe_uri

LABEL_TAG, OVERRIDES_TAG, RUN_NAME_TAG = "gne.label", "gne.overrides", "mlflow.runName"
DEFAULTS = "(defaults)"  # gne.overrides of a run of the system's default config
# overrides that say where and how a run ran, not what it is (the config hash skips them too)
NOT_CONFIG = ("seed", "threads", "progress", "device", "env")
NOT_CONFIG_PREFIXES = ("tracking.", "hydra.", "hydra/")
# what an agent's name already states (RSActor, MBPO, EpsGreedyExplore(ε=...), model-free,
# (n=..,L=..)): left out of its label, kept in gne.overrides
IN_NAME = ("explorer", "actor", "runner", "budget.n", "budget.L", "explorer.epsilon")
# what an agent's name means beyond its bricks: the paper's Guide&Explore scores rollouts with
# the guide's bootstrapped value (Table 1's "DQN(n=100,L=10)-Guide&Explore" is value=bootstrap)
IMPLIED = {"Guide&Explore": ("value=bootstrap",)}
# the experiment gne.run writes to by default, before runs were kept per system
BASE_EXPERIMENT = "gne"
NOTE_TAG = "mlflow.note.content"  # the experiment's description on its page in the UI
# the experiment tag that marks a paper artifact's experiment of summary runs (gne.report.summary)
KIND_TAG, ARTIFACT_KIND = "gne.kind", "artifact"


def system_experiment(experiment: str, env: str) -> str:
    """The MLflow experiment that holds ``env``'s runs of ``experiment``.

    Args:
        experiment: the experiment a run is made for (``tracking.experiment``, e.g. ``gne``).
        env: the system's name (``env.name``).

    Returns:
        ``<experiment>/<env>`` (``experiment`` itself when it already is one).
    """
    return experiment if experiment.endswith(f"/{env}") else f"{experiment}/{env}"


def lookup_experiments(experiment: str, env: str) -> list[str]:
    """Where ``env``'s runs of ``experiment`` are found, first the one new runs go to.

    Args:
        experiment: the experiment a run is made for.
        env: the system's name.

    Returns:
        ``[<experiment>/<env>, <experiment>]``: the second holds what ``gne.run`` wrote there
        by itself (its ``tracking.experiment``) and stores made before the per-system layout.
    """
    return list(dict.fromkeys([system_experiment(experiment, env), experiment]))


def describe_experiment(client: MlflowClient, exp_id: str, env: str) -> None:
    """Give a per-system experiment the description its UI page shows, once (a description
    someone wrote stays)."""
    exp = client.get_experiment(exp_id)
    if exp.tags.get(NOTE_TAG):
        return
    client.set_experiment_tag(exp_id, NOTE_TAG, (
        f"The {env} runs: one run per (config, seed); the paper's MAR and MRCP are the metrics "
        "`mar` and `mrcp`. A paper table's rows are the experiments `gne/table1`, `gne/table6`, … "
        "(one run per row). To compare any runs here, filter first (the table loads 100 runs, and "
        "grouping and charts see only those), e.g. tags.`gne.label` LIKE 'MBPO%', then Group by → "
        "Tags → gne.label (one curve per config, averaged over its seeds) and the Chart view's "
        "`mean_reward` (per episode τ). "
        "`gne.overrides` is what to add to `python -m gne.run env=" + env + "` to rerun a "
        "config; `gne.config_hash` is what reuse matches."))


def portable(text: str, root: Optional[Path] = None) -> str:
    """``text`` with the project root's absolute path taken out: a path under it becomes
    relative (``sqlite:////abs/root/mlflow.db`` → ``sqlite:///mlflow.db``), so what a run
    stores names no machine's folders.

    Args:
        text: a param or tag value (a URI, a path, a command line).
        root: the project root to take out (default: this checkout's).

    Returns:
        The text with ``<root>/`` removed and ``<root>`` alone as ``.``.
    """
    base = str(root or project_root()).rstrip("/")
    if not base or not text:
        return text
    if text == base:
        return "."
    return text.replace(base + "/", "")


def portable_values(values: dict[str, str], roots: Sequence[Path] = ()) -> dict[str, str]:
    """Every value made :func:`portable` (this checkout's root and ``roots``), a URI's
    password masked; a local clone's ``mlflow.source.git.repoURL`` (a path) left out."""
    out = {}
    for key, value in values.items():
        text = str(value)
        if key == "mlflow.source.git.repoURL" and "://" not in text and not text.startswith("git@"):
            continue
        for root in (*roots, project_root()):
            text = portable(text, root)
        out[key] = safe_uri(text) if key == "tracking.uri" else text
    return out


@functools.lru_cache(maxsize=None)
def default_choices() -> dict[str, str]:
    """The option each config group composes by default (``conf/config.yaml``), ``${env}``
    where it follows the system."""
    conf = Path(__file__).resolve().parents[2] / "conf" / "config.yaml"
    try:
        defaults = yaml.safe_load(conf.read_text()).get("defaults", [])
    except (OSError, AttributeError, yaml.YAMLError):
        return {}
    return {str(k): str(v) for item in defaults if isinstance(item, dict) for k, v in item.items()}


@functools.lru_cache(maxsize=None)
def same_option(group: str, option: str) -> Optional[str]:
    """The option that ``group``'s ``option`` only names again, where its file is nothing but
    ``defaults: [<other>, _self_]`` (``guide/cartpole.yaml`` is ``sac``); else None."""
    conf = Path(__file__).resolve().parents[2] / "conf" / group / f"{option}.yaml"
    try:
        body = yaml.safe_load(conf.read_text())
    except (OSError, yaml.YAMLError):
        return None
    if not isinstance(body, dict) or set(body) != {"defaults"}:
        return None
    named = [d for d in body["defaults"] if d != "_self_"]
    return str(named[0]) if len(named) == 1 and isinstance(named[0], str) else None


def command_overrides(command: str) -> Optional[list[str]]:
    """The overrides of a ``python -m gne.run ...`` command line (tag ``mlflow.source.name``),
    None when it is another command."""
    try:
        words = shlex.split(command)
    except ValueError:
        return None
    if "gne.run" not in words:
        return None
    return [w for w in words[words.index("gne.run") + 1:] if "=" in w and not w.startswith("-")]


def config_overrides(overrides: Sequence[str], env: str) -> list[str]:
    """The overrides that make a run's config differ from ``env``'s default one: the
    system, seed, tracking, threads, device and Hydra's own left out, and every group
    option that is its default (``explorer=random``, ``guide=<env>``, ...).

    Args:
        overrides: the run's Hydra overrides (``key=value``, ``+key=value``).
        env: the system's name.

    Returns:
        The rest, ``key=value`` each, in the order given.
    """
    defaults = default_choices()
    out = []
    for item in overrides:
        key, _, value = item.partition("=")
        key = key.lstrip("+~")
        if key in NOT_CONFIG or key.startswith(NOT_CONFIG_PREFIXES):
            continue
        default = defaults.get(key)
        if default is not None:
            chosen = default.replace("${env}", env)
            if value in (chosen, same_option(key, chosen)):  # guide=sac on Cartpole is its default
                continue
        out.append(f"{key}={value}")
    return out


def table_name(agent: str, params: dict[str, str]) -> str:
    """The agent's name as the tables print it: ``model-free DQN`` for the model-free
    runner, ``EpsGreedyExplore(ε per rollout)`` where no fixed ε is set (the paper writes
    it without parameters), else ``gne.agent`` as it is."""
    name = agent
    if params.get("runner.kind") == "model_free":
        name = f"model-free {name}"
    if name.endswith("EpsGreedyExplore"):
        name += "(ε per rollout)"
    return name


def label(agent: str, params: dict[str, str], overrides: Optional[Sequence[str]]) -> str:
    """Tag ``gne.label``: :func:`table_name`, then in brackets the overrides that tell
    configs of that name apart (what the name does not already state: :data:`IN_NAME`).

    Args:
        agent: the run's ``gne.agent``.
        params: its params (the flattened config, as strings).
        overrides: its :func:`config_overrides`, None where unknown.

    Returns:
        E.g. ``MBPO(DQN)`` or ``MBPO(DQN) [guide=dqn_weak]``.
    """
    implied = IMPLIED.get(next((k for k in IMPLIED if k in agent), ""), ())
    given = {o.partition("=")[0] for o in overrides or ()}
    rest = [o for o in overrides or () if o.partition("=")[0] not in IN_NAME and o not in implied]
    if overrides is not None:  # a name without what it implies says so (G&E on value=total)
        for k, _, v in (i.partition("=") for i in implied):
            # the composed choice (a preset may set it), else the group's default
            chosen = params.get(f"{k}.kind") or default_choices().get(k, "?")
            if k not in given and chosen != v:
                rest.append(f"{k}={chosen}")
    name = table_name(agent, params)
    return f"{name} [{' '.join(rest)}]" if rest else name


def display_tags(agent: str, params: dict[str, str], overrides: Optional[Sequence[str]],
                 env: str, seed: object) -> dict[str, str]:
    """The tags by which the UI shows a run: ``gne.label``, ``gne.overrides`` (when the
    overrides are known) and its run name ``<label>-seed<seed>``.

    Args:
        agent: the run's ``gne.agent``.
        params: its params as strings.
        overrides: the Hydra overrides it was run with (the whole list), None where unknown.
        env: its system.
        seed: its seed.

    Returns:
        The three tags (two without the overrides).
    """
    differ = None if overrides is None else config_overrides(overrides, env)
    name = label(agent, params, differ)
    tags = {LABEL_TAG: name, RUN_NAME_TAG: f"{name}-seed{seed}"}
    if differ is not None:
        tags[OVERRIDES_TAG] = " ".join(differ) or DEFAULTS
    return tags


def relabelled(rec: dict) -> dict[str, str]:
    """The display tags (``gne.label``, ``gne.overrides``, run name) a record gets with the
    current code's naming, where its command is known: display only, outside the config hash,
    so a record archived under an older naming restores named as a run made now."""
    tags = rec.get("tags", {})
    overrides = command_overrides(tags.get("mlflow.source.name", ""))
    if "gne.agent" not in tags or overrides is None:
        return {}
    return display_tags(tags["gne.agent"], rec.get("params", {}), overrides, tags.get("gne.env", ""),
                        tags.get("gne.seed", rec.get("params", {}).get("seed", "")))
