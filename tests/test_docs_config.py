"""docs/config.md is generated from the config dataclasses' field docstrings and must stay in step."""

from __future__ import annotations

from tether import docs_config


def test_config_reference_is_up_to_date():
    expected = docs_config.render()
    current = docs_config.PAGE.read_text(encoding="utf-8")
    assert current == expected, (f"docs/config.md is out of date with the config dataclasses: "
                                 f"run `{docs_config.REGENERATE}` and commit docs/config.md")


def test_every_config_key_is_on_the_page():
    page = docs_config.PAGE.read_text(encoding="utf-8")
    for key in ("`seed`", "`training.stop_when.validation_success`", "`world.max_ticks`",
                "`episodes.gate_curriculum.every_episodes`", "`algorithm.greedy_ensemble`",
                "`algorithm.epsilon_decay_per_step`", "`algorithm.policy_delay`"):
        assert f"| {key} |" in page


def test_field_docstrings_are_read_from_the_source():
    from learner.config import StopWhen
    from learner.dqn import DQNConfig

    assert docs_config.field_docstrings(StopWhen)["validation_episodes"].startswith("Validation episodes")
    inherited = docs_config.field_docstrings(DQNConfig)
    assert inherited["gamma"] == "Discount factor per tick (0.1 s)."
    assert inherited["learning_rate"] == "Adam step size."
