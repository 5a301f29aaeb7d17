"""The shared validators: every config's errors name the parameter and say what was expected."""

import dataclasses

import pytest

from neuroloop_nodes.configbase import ConfigError, ConfigSection, check_choice, check_enum, check_path, check_range, check_regex
from neuroloop_nodes.recording.recorder_config import RecorderNodeConfig
from neuroloop_nodes.sim.sim_config import SimNodeConfig
from neuroloop_nodes.nodes.replay_params import FnirsReplayNodeConfig
from neuroloop_nodes.types import Granularity, InteractionTask


def test_each_validator_names_the_parameter_and_what_it_expected(tmp_path):
    check_range("x", 0.5, 0, 1)
    with pytest.raises(ConfigError, match=r"parameter 'x' must be in \(0, inf\], got 0 \(0 = off\)$"):
        check_range("x", 0, 0, lo_open=True, hint="0 = off")
    check_enum("g", "ternary", Granularity)
    with pytest.raises(ConfigError, match=r"parameter 'g' must be binary, ternary or continuous, got 'fine'"):
        check_enum("g", "fine", Granularity)
    with pytest.raises(ConfigError, match=r"'t' must be passive, active or pooled, got 'both'"):
        check_enum("t", "both", InteractionTask)
    with pytest.raises(ConfigError, match=r"parameter 'c' must be one of \['a', 'b'\], got 'z'"):
        check_choice("c", "z", ("a", "b"))
    check_path("p", str(tmp_path), "a directory", exists=True)
    with pytest.raises(ConfigError, match=r"parameter 'p' must name a bag directory, got ''"):
        check_path("p", "", "a bag directory")
    with pytest.raises(ConfigError, match=r"parameter 'p': a file '.*nope' does not exist"):
        check_path("p", str(tmp_path / "nope"), "a file", exists=True)
    with pytest.raises(ConfigError, match=r"parameter 'r' is not a valid regular expression"):
        check_regex("r", "([")


@pytest.mark.parametrize("cls, data, match", [
    (RecorderNodeConfig, {"regex": "(["}, r"parameter 'regex' is not a valid regular expression"),
    (RecorderNodeConfig, {"chunk_size": 10}, r"parameter 'chunk_size' must be in \[1024, inf\], got 10"),
    (RecorderNodeConfig, {"output_dir": ""}, r"parameter 'output_dir' must name"),
    (SimNodeConfig, {"n_sims": 2, "sim_index": 2}, r"parameter 'sim_index' must be in \[0, 2\), got 2 \(n_sims is 2\)"),
    (SimNodeConfig, {"env_id": "Hopper-v4"}, r"parameter 'env_id' must be one of"),
    (FnirsReplayNodeConfig, {"granularity": "fine"}, r"parameter 'granularity' must be binary, ternary or continuous"),
    (FnirsReplayNodeConfig, {"source": "xdf"}, r"parameter 'recording' must name the xdf file that source xdf replays"),
    (FnirsReplayNodeConfig, {"source": "lsl", "rate_factor": 0.0}, r"'rate_factor' must be in \(0, inf\].*source: lsl"),
])
def test_the_node_configs_use_them(cls, data, match):
    with pytest.raises(ConfigError, match=match):
        cls.from_dict(data)


def test_command_line_options_come_from_the_section():
    import argparse

    from neuroloop_nodes.configbase import add_config_options, config_from_options, given_options

    @dataclasses.dataclass
    class Opts(ConfigSection):
        rate: float = 0.5  # how often, in % of steps
        count: int = 3
        name: str = "a"
        on: bool = False
        sizes: tuple[int, ...] = (1, 2)

        def validate(self) -> None:
            if self.count < 1:
                raise ConfigError(f"opts.count must be >= 1, got {self.count}")

    ap = argparse.ArgumentParser()
    assert add_config_options(ap, Opts) == ["--rate", "--count", "--name", "--on"]  # tuples are --set's
    assert "how often, in % of steps (default: 0.5)" in " ".join(ap.format_help().split())
    a = ap.parse_args(["--count", "7", "--on", "true"])
    assert given_options(a, Opts) == ["--count", "--on"]
    assert config_from_options(a, Opts) == Opts(count=7, on=True)
    with pytest.raises(ConfigError, match="opts.count must be >= 1"):
        config_from_options(ap.parse_args(["--count", "0"]), Opts)
    with pytest.raises(SystemExit):
        ap.parse_args(["--on", "maybe"])
