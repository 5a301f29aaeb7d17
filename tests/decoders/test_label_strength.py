"""F1 rises with the synthetic label strength, and is at chance without it.

Leave-one-participant-out over 6 two-minute passive participants (at one minute, a session holds
too few episodes for the lagged response to follow the labels: 0.57 at strength 4 or 8). (By-episode
CV is not used here: within a participant the slow drift is shared by
neighbouring episodes of one run, so it reads above chance even at strength 0.)"""


from neuroloop_nodes.data.loader import load_dataset
from neuroloop_nodes.data.synthetic import SyntheticConfig, generate_dataset
from neuroloop_nodes.decoders.evaluation import cross_validate, dataset_windows


def _episode_cv_f1(tmp, strength):
    out = tmp / f"s{strength}"
    generate_dataset(out, SyntheticConfig.small(n_active=0, n_passive=6, label_strength=strength, seed=11,
                                                   session_minutes_min=1.8, session_minutes_max=2.2))
    r = cross_validate(dataset_windows(load_dataset(out, "passive")), "binary", "lopo")
    return r.pooled["f1_macro"], r.pooled["chance_f1_macro"]


def test_f1_rises_with_label_strength(tmp_path):
    f0, chance = _episode_cv_f1(tmp_path, 0.0)
    f_strong, _ = _episode_cv_f1(tmp_path, 4.0)
    assert abs(f0 - chance) < 0.1, (f0, chance)  # no label signal: chance level
    assert f_strong > chance + 0.08, (f_strong, chance)  # clearly above chance (0.64 vs 0.50 here)
    assert f_strong > f0 + 0.08
