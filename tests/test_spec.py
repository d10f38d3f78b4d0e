"""train/spec.py: every key of a hyperparameter file declared once and checked before
anything starts, in one line naming the file and the key; the shipped files load; the
YAML headers agree with the declaration; the zoo files' SB3 keys pass the same checks."""

from __future__ import annotations

import re

import pytest
import yaml

from envs import ENV_ID
from train.spec import (
    ALGOS,
    HYPERPARAMS_DIR,
    RETIRED,
    SET_BY_TRAIN,
    TRAINING_KEYS,
    LinearSchedule,
    key_table,
    load_spec,
    override,
    parse_spec,
    sb3_keys,
)

# every shipped hyperparameter file and the algorithm it is for
SHIPPED = {"ppo.yml": "ppo", "ppo_valve.yml": "ppo", "ppo_rate.yml": "ppo", "ppo_peak.yml": "ppo",
           "ppo_peak_valve.yml": "ppo",
           "sac.yml": "sac",
           "td3.yml": "td3", "recurrent_ppo.yml": "recurrent_ppo"}
# the zoo files, the project file each mirrors, and the keys only zoo reads
ZOO = {"ppo": "ppo_rate.yml", "sac": "sac.yml", "td3": "td3.yml"}
ZOO_ONLY = ("n_timesteps", "vec_env_wrapper", "callback")
HEADER_WIDTH = 88  # key_table's width in ppo.yml: 92 columns with the "#   " before it
BASE = yaml.safe_load((HYPERPARAMS_DIR / "ppo.yml").read_text())[ENV_ID]


def _table(name: str) -> dict:
    return yaml.safe_load((HYPERPARAMS_DIR / name).read_text())


def _error(entry: dict, algo: str = "ppo") -> str:
    with pytest.raises(ValueError) as err:
        parse_spec(algo, entry, "x.yml")
    message = str(err.value)
    assert "\n" not in message and message.startswith("x.yml: "), message
    return message


def test_every_shipped_file_is_listed_and_loads_for_its_algorithm():
    assert {p.name for p in HYPERPARAMS_DIR.glob("*.yml")} == set(SHIPPED)
    for name, algo in SHIPPED.items():
        spec = load_spec(algo, HYPERPARAMS_DIR / name)
        assert spec.algo == algo and spec.raw == _table(name)[ENV_ID], name
        assert spec.n_envs % 20 == 0 and spec.policy.startswith("Mlp"), name
        for env_id, entry in _table(name).items():  # the default entries too
            parse_spec(algo, entry, f"{name}:{env_id}")
    assert load_spec("ppo").source == "train/hyperparams/ppo.yml"


def test_the_shipped_setups_act_as_their_names_say():
    ppo, valve, rate = (load_spec("ppo", HYPERPARAMS_DIR / n)
                        for n in ("ppo.yml", "ppo_valve.yml", "ppo_rate.yml"))
    assert ppo.interface == {"kind": "residual", "rate": 0.1, "offset": 0.05,
                             "scale_observations": True, "history": 3}
    assert ppo.warm_start is None and ppo.env_kwargs == {"reward_energy_weight": 1.0}
    assert valve.interface == ppo.interface
    assert valve.env_kwargs["action_mode"] == "valve"
    assert valve.warm_start == {"controller": "peak_seeking", "steps": 2000, "epochs": 10,
                                "smoothing": 0.3}
    assert rate.interface == {"kind": "rate", "max_step": 0.05, "scale_observations": True,
                              "history": 3}
    assert rate.warm_start["controller"] == "slip_tracking"
    for algo in ("sac", "td3"):
        assert load_spec(algo).interface == rate.interface


def test_defaults_are_filled_and_null_is_the_default():
    spec = parse_spec("ppo", {"interface": {"kind": "residual", "rate": 0.2},
                              "warm_start": {}, "n_envs": None, "policy": None})
    assert spec.interface == {"kind": "residual", "rate": 0.2, "offset": 0.0,
                              "scale_observations": False, "history": 1}
    assert spec.warm_start == {"controller": "slip_tracking", "steps": 2000, "epochs": 10,
                               "smoothing": 0.3}
    assert (spec.n_envs, spec.policy, spec.env_kwargs, spec.sb3) == (None, "MlpPolicy", {}, {})
    assert parse_spec("sac", {"interface": None}).interface is None
    direct = parse_spec("ppo", {"interface": {"kind": "direct", "history": 2}}).interface
    assert direct == {"kind": "direct", "scale_observations": False, "history": 2}


def test_schedules_are_made_and_the_arguments_as_written_kept():
    spec = parse_spec("ppo", {"learning_rate": "lin_3.0e-4", "clip_range": 0.2, "n_steps": 8})
    assert spec.sb3["learning_rate"] == LinearSchedule(3.0e-4)
    assert spec.sb3["learning_rate"](0.25) == pytest.approx(0.75e-4)
    assert spec.sb3["clip_range"] == 0.2 and spec.sb3["n_steps"] == 8
    assert {k: spec.raw[k] for k in spec.sb3}["learning_rate"] == "lin_3.0e-4"


def test_sb3_keys_are_the_constructor_s_less_what_train_sets():
    names = {algo: [k.name for k in sb3_keys(algo)] for algo in ALGOS}
    for algo, keys in names.items():
        assert not set(keys) & set(SET_BY_TRAIN) and "learning_rate" in keys, algo
    assert "n_steps" in names["ppo"] and "buffer_size" in names["sac"]
    assert "policy_delay" in names["td3"] and "policy_delay" not in names["sac"]
    types = {k.name: k.type for k in sb3_keys("ppo")}
    assert types["learning_rate"] == "float | lin_X" and types["n_steps"] == "int"
    assert types["policy_kwargs"] == "mapping | null" and types["target_kl"] == "float | null"


@pytest.mark.parametrize("change, message", [
    # the training keys
    ({"n_envs": 0}, "x.yml: n_envs: must be >= 1, got 0"),
    ({"n_envs": "40"}, "x.yml: n_envs: must be int, got '40' (YAML reads 1e-4 as text"),
    ({"n_envs": True}, "x.yml: n_envs: must be int, got True"),
    ({"env_kwargs": [1]}, "x.yml: env_kwargs: must be mapping, got [1]"),
    ({"env_kwargs": {"thetta": 1.0}}, "x.yml: env_kwargs: unknown config key(s) ['thetta']"),
    ({"policy": 3}, "x.yml: policy: must be str, got 3"),
    # the interface and its sub-keys
    ({"interface": "residual"}, "x.yml: interface: must be mapping, got 'residual'"),
    ({"interface": {"rate": 0.1}}, "x.yml: interface.kind: missing; give one of ['direct'"),
    ({"interface": {"kind": "slip_target"}},
     "x.yml: interface.kind: must be one of ['direct', 'rate', 'residual', "
     "'estimate_residual'], got 'slip_target'"),
    ({"interface": {"kind": "rate"}},
     "x.yml: interface.max_step: missing with kind rate; give float in (0, 1] [-]"),
    ({"interface": {"kind": "residual"}},
     "x.yml: interface.rate: missing with kind residual; give float > 0 [1/s]"),
    ({"interface": {"kind": "rate", "max_step": 0}},
     "x.yml: interface.max_step: must be in (0, 1], got 0"),
    ({"interface": {"kind": "rate", "max_step": 1.5}},
     "x.yml: interface.max_step: must be in (0, 1], got 1.5"),
    ({"interface": {"kind": "residual", "rate": -0.1}},
     "x.yml: interface.rate: must be > 0, got -0.1"),
    ({"interface": {"kind": "residual", "rate": float("inf")}},
     "x.yml: interface.rate: must be > 0, got inf"),
    ({"interface": {"kind": "residual", "rate": 0.1, "offset": 0.5}},
     "x.yml: interface.offset: must be in [0, 0.5), got 0.5"),
    ({"interface": {"kind": "direct", "rate": 0.1}},
     "x.yml: interface.rate: only with kind residual, not 'direct'"),
    ({"interface": {"kind": "rate", "max_step": 0.05, "offset": 0.1}},
     "x.yml: interface.offset: only with kind residual or estimate_residual, not 'rate'"),
    ({"interface": {"kind": "residual", "rate": 0.1, "max_step": 0.05}},
     "x.yml: interface.max_step: only with kind rate, not 'residual'"),
    ({"interface": {"kind": "direct", "history": 0}},
     "x.yml: interface.history: must be >= 1, got 0"),
    ({"interface": {"kind": "direct", "history": 1.5}},
     "x.yml: interface.history: must be int, got 1.5"),
    ({"interface": {"kind": "direct", "scale_observations": "yes"}},
     "x.yml: interface.scale_observations: must be bool, got 'yes'"),
    ({"interface": {"kind": "direct", "histroy": 2}},
     "x.yml: interface.histroy: unknown key; valid: ['kind', 'scale_observations', "
     "'history']"),
    # the warm start and its sub-keys
    ({"warm_start": "slip_tracking"}, "x.yml: warm_start: must be mapping"),
    ({"warm_start": {"controller": "pid"}},
     "x.yml: warm_start.controller: must be one of ['slip_tracking'"),
    ({"warm_start": {"steps": 0}}, "x.yml: warm_start.steps: must be >= 1, got 0"),
    ({"warm_start": {"epochs": 2.5}}, "x.yml: warm_start.epochs: must be int, got 2.5"),
    ({"warm_start": {"smoothing": 1.0}},
     "x.yml: warm_start.smoothing: must be in [0, 1), got 1.0"),
    ({"warm_start": {"stepz": 10}}, "x.yml: warm_start.stepz: unknown key; valid: "
     "['controller', 'steps', 'epochs', 'smoothing']"),
    ({"warm_start": {}, "interface": None},
     "x.yml: warm_start: needs an interface: the expert acts through it"),
    # SB3's arguments
    ({"learning_rate": "lin_x"}, "x.yml: learning_rate: must be float | lin_X, got 'lin_x'"),
    ({"learning_rate": "lin_-1"}, "x.yml: learning_rate: must be float | lin_X, got 'lin_-1'"),
    ({"learning_rate": "1e-4"}, "x.yml: learning_rate: must be float | lin_X, got '1e-4' "
     "(YAML reads 1e-4 as text; write 1.0e-4)"),
    ({"n_steps": 12.5}, "x.yml: n_steps: must be int, got 12.5"),
    ({"normalize_advantage": 1}, "x.yml: normalize_advantage: must be bool, got 1"),
    ({"policy_kwargs": [64, 64]}, "x.yml: policy_kwargs: must be mapping | null, got [64, 64]"),
    ({"learning_rat": 3.0e-4}, "x.yml: learning_rat: unknown key of a PPO entry; valid: "
     "['n_envs', 'env_kwargs', 'policy', 'interface', 'warm_start', 'learning_rate'"),
])
def test_a_bad_key_is_one_line_naming_the_file_and_the_key(change, message):
    assert _error({**BASE, **change}).startswith(message)


@pytest.mark.parametrize("key", sorted(RETIRED))
def test_the_flat_interface_keys_are_unknown_with_a_hint(key):
    message = _error({**BASE, key: 0.1})
    assert message.startswith(f"x.yml: {key}: unknown key; ")
    assert ("interface: {" in message) != ("commit 519511c" in message), message


def test_keys_of_other_algorithms_are_refused_and_sub_keys_prefixed():
    rate = {"interface": {"kind": "rate", "max_step": 0.05}}
    assert _error({**rate, "warm_start": {}}, "sac") == \
        "x.yml: warm_start: only for ppo, not sac"
    assert _error({**rate, "n_epochs": 5}, "td3").startswith(
        "x.yml: n_epochs: unknown key of a TD3 entry")
    with pytest.raises(ValueError, match=r"^s\.yml: grid\.hyperparams\.interface\.max_step: "):
        parse_spec("sac", {"interface": {"kind": "rate"}}, "s.yml", "grid.hyperparams")
    with pytest.raises(ValueError, match=r"^unknown algorithm 'a2c'; valid: \['ppo'"):
        parse_spec("a2c", {})


@pytest.mark.parametrize("text, message", [
    ("other-v0: {n_envs: 4}\n", "no entry for 'QuarterCarBraking-v0' nor 'default'"),
    ("default: {n_envs: [\n", "not valid YAML"),
    ("- 1\n", "a hyperparameter file maps env ids (or 'default') to entries"),
    ("default: {residual_rate: 0.1}\n", "residual_rate: unknown key; residual actions are "
     "interface: {kind: residual, rate: ...}"),
])
def test_a_bad_file_is_one_line_naming_it(tmp_path, text, message):
    path = tmp_path / "h.yml"
    path.write_text(text)
    with pytest.raises(ValueError) as err:
        load_spec("ppo", path)
    assert str(err.value).startswith(f"{path}: ") and message in str(err.value)
    assert "\n" not in str(err.value)


def test_a_missing_file_is_named():
    with pytest.raises(ValueError, match="^hyperparameter file '.*h.yml' does not exist$"):
        load_spec("ppo", HYPERPARAMS_DIR / "h.yml")


def test_override_replaces_keys_whole_and_dotted_ones_inside_their_mapping():
    entry = {"interface": {"kind": "residual", "rate": 0.1}, "n_steps": 128}
    assert override(entry, {"interface.rate": 0.2, "n_steps": 64}) == {
        "interface": {"kind": "residual", "rate": 0.2}, "n_steps": 64}
    assert override(entry, {"interface": None}) == {"interface": None, "n_steps": 128}
    assert override({}, {"warm_start.steps": 10}) == {"warm_start": {"steps": 10}}
    assert entry["interface"]["rate"] == 0.1  # the entry itself is left as it was


# ---------------------------------------------------------------- the headers

def _header(name: str) -> list[str]:
    """The comment lines before a file's first entry."""
    lines = (HYPERPARAMS_DIR / name).read_text().splitlines()
    return lines[:next(i for i, line in enumerate(lines) if not line.startswith("#"))]


def _documented(lines: list[str]) -> list[str]:
    """The keys of a header's key list (``#   name  type...``, sub-keys indented by two:
    given dotted)."""
    keys, parent = [], ""
    for line in lines:
        match = re.match(r"#   ( *)(\w+)  +\S", line)
        if match:
            name = match.group(2)
            if match.group(1):
                name = f"{parent}.{name}"
            else:
                parent = name
            keys.append(name)
    return keys


def _declared(algo: str) -> list[str]:
    return [f"{k.name}.{s.name}" if s else k.name for k in TRAINING_KEYS if algo in k.algos
            for s in (None, *k.keys)]


def test_ppo_yml_s_header_is_the_key_table():
    expected = "\n".join("#   " + line for line in key_table("ppo", width=HEADER_WIDTH)
                         .splitlines())
    assert expected in "\n".join(_header("ppo.yml")), (
        "ppo.yml's key list must be key_table('ppo', width=88) with '#   ' before each line:\n"
        + expected)
    assert max(len(line) for line in _header("ppo.yml")) <= 92


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_every_header_documents_keys_that_exist_and_ppo_yml_s_every_key(name):
    documented = _documented(_header(name))
    assert set(documented) <= set(_declared(SHIPPED[name])), name
    if name == "ppo.yml":
        assert documented == _declared("ppo")
        assert all(key in documented for algo in ALGOS for key in _declared(algo))
    else:
        assert "ppo.yml's header" in " ".join(line[1:].strip() for line in _header(name))


def test_the_key_table_renders_every_algorithm_s_keys():
    for algo in ALGOS:
        table = key_table(algo, sb3=True)
        names = re.findall(r"^ *(\w+)  ", table, re.M)
        assert names == [*(key.split(".")[-1] for key in _declared(algo)),
                         *(k.name for k in sb3_keys(algo))], algo
        assert ("warm_start" in names) == (algo == "ppo")


# ---------------------------------------------------------------- the zoo files

@pytest.mark.parametrize("algo", sorted(ZOO))
def test_zoo_files_sb3_keys_pass_the_spec_and_agree_with_the_project_file(algo):
    zoo = yaml.safe_load((HYPERPARAMS_DIR / "zoo" / f"{algo}.yml").read_text())
    ours = _table(ZOO[algo])
    assert set(zoo) == set(ours)
    for env_id, entry in zoo.items():
        theirs = parse_spec(algo, {k: v for k, v in entry.items() if k not in ZOO_ONLY},
                            f"zoo/{algo}.yml")
        mine = parse_spec(algo, ours[env_id], ZOO[algo])
        assert theirs.raw == {k: v for k, v in ours[env_id].items()
                              if k not in ("interface", "warm_start")}, env_id
        assert (theirs.sb3, theirs.n_envs, theirs.env_kwargs, theirs.policy) == (
            mine.sb3, mine.n_envs, mine.env_kwargs, mine.policy), env_id


# ---------------------------------------------------------------- the interfaces built

@pytest.mark.parametrize("interface, env_kwargs", [
    ({"kind": "direct"}, {}),
    ({"kind": "direct", "history": 3}, {"action_mode": "valve", "actuator": "hydraulic"}),
    ({"kind": "rate", "max_step": 0.05}, {}),
    ({"kind": "residual", "rate": 0.1}, {}),
    ({"kind": "residual", "rate": 0.1, "offset": 0.05},
     {"action_mode": "valve", "actuator": "hydraulic"}),
])
def test_every_kind_s_checked_keys_build_its_adapter(interface, env_kwargs):
    """What the spec passes (the kind's keys, defaults filled) is what the adapter of
    the kind (agents.adapters.ADAPTERS) is built from."""
    from agents.adapters import adapter_class
    from envs.config import resolve_config

    keys = dict(parse_spec("ppo", {"interface": interface, "env_kwargs": env_kwargs}).interface)
    kind = keys.pop("kind")
    del keys["scale_observations"], keys["history"]
    adapter = adapter_class(kind).from_config(keys, resolve_config(env_kwargs))
    assert adapter.kind == kind
    assert adapter.action_mode == resolve_config(env_kwargs)["action_mode"]
