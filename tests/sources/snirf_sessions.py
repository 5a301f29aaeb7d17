"""Calibration sessions of a lab's own device, written as SNIRF files here (nothing downloaded): a
participant watches labelled events (a stim per event, named by its binary label) and the
prefrontal haemoglobin answers each with a canonical-shaped response, larger after a "1" (not
optimal). Three montages, each with probe positions, as the snirf package (the format's reference
library) writes them:

- ``hb``: processed haemoglobin in mol/L (dataType 99999, HbO / HbR), three source-detector pairs;
- ``od``: optical density at 760 and 850 nm (dataType 99999, dOD), two pairs;
- ``cw``: raw continuous-wave intensity at 760 and 850 nm (dataType 1), two pairs.
"""

from __future__ import annotations

import numpy as np

RATE = 10.0  # Hz: the device's rate; the reader resamples to the decoder's 5.2 Hz
MONTAGES = {"hb": 3, "od": 2, "cw": 2}  # source-detector pairs


def _hrf(t):
    """A canonical double-gamma shape, peak near 5 s."""
    from scipy.stats import gamma

    h = gamma.pdf(t, 6) - gamma.pdf(t, 16) / 6
    return h / h.max()


def responses(n_samples: int, seed: int, n_pairs: int, strength: float = 0.35):
    """(times, hbo (M, P), hbr (M, P) in uM, events [(time, label)])."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) / RATE
    onsets = np.arange(5.0, t[-1] - 15.0, 4.0) + rng.uniform(-0.5, 0.5, size=len(np.arange(5.0, t[-1] - 15.0, 4.0)))
    labels = rng.integers(0, 2, len(onsets))
    drive = np.zeros(n_samples)
    for o, y in zip(onsets, labels):
        k = t >= o
        drive[k] += (0.3 + strength * y) * _hrf(t[k] - o)
    gain = rng.uniform(0.7, 1.3, n_pairs)
    drift = np.cumsum(rng.standard_normal((n_samples, n_pairs)), axis=0) * 0.002
    hbo = drive[:, None] * gain + 0.4 * rng.standard_normal((n_samples, n_pairs)) + drift
    hbr = -0.35 * drive[:, None] * gain + 0.2 * rng.standard_normal((n_samples, n_pairs)) + 0.5 * drift
    return t, hbo, hbr, [(float(o), int(y)) for o, y in zip(onsets, labels)]


def write_session(path, montage: str = "hb", seed: int = 0, subject: str = "p01", seconds: float = 240.0,
                  nan_stretch: bool = False):
    """A SNIRF calibration session of ``montage``; returns its events [(time, label)]."""
    import snirf

    pairs = MONTAGES[montage]
    t, hbo, hbr, events = responses(int(seconds * RATE), seed, pairs)
    if montage == "hb":
        cols = [(p, kind) for p in range(pairs) for kind in ("HbO", "HbR")]
        data = np.column_stack([(hbo if k == "HbO" else hbr)[:, p] for p, k in cols]) * 1e-6  # uM -> mol/L
    else:
        # optical density of a 3 cm channel, ppf 6: OD = (eps_hbo * hbo + eps_hbr * hbr) * L * ppf (order 1e-3)
        eps = {760: (0.0015, 0.0038), 850: (0.0026, 0.0018)}  # per uM per cm, roughly
        cols = [(p, wl) for p in range(pairs) for wl in (760, 850)]
        od = np.column_stack([(eps[wl][0] * hbo[:, p] + eps[wl][1] * hbr[:, p]) * 3.0 * 6.0 / 10 for p, wl in cols])
        data = od if montage == "od" else 2.0 * np.exp(-od)
    if nan_stretch:
        data[600:604, 0] = np.nan
    with snirf.Snirf(str(path), "w") as f:
        f.nirs.appendGroup()
        n = f.nirs[0]
        for k, v in (("SubjectID", subject), ("MeasurementDate", "2026-12-23"), ("MeasurementTime", "12:00:00"),
                     ("LengthUnit", "m"), ("TimeUnit", "s"), ("FrequencyUnit", "Hz")):
            setattr(n.metaDataTags, k, v)
        n.data.appendGroup()
        d = n.data[0]
        d.time, d.dataTimeSeries = t, data
        for k, (p, what) in enumerate(cols):
            d.measurementList.appendGroup()
            ml = d.measurementList[k]
            ml.sourceIndex = ml.detectorIndex = p + 1
            if montage == "hb":
                ml.wavelengthIndex, ml.dataType, ml.dataTypeLabel, ml.dataTypeIndex = 1, 99999, what, 1
                ml.dataUnit = "M"
            elif montage == "od":
                ml.wavelengthIndex, ml.dataType, ml.dataTypeLabel, ml.dataTypeIndex = (1 if what == 760 else 2), 99999, "dOD", 1
            else:
                ml.wavelengthIndex, ml.dataType, ml.dataTypeIndex = (1 if what == 760 else 2), 1, 1
        n.probe.wavelengths = np.array([760.0, 850.0])
        # left, right (and middle) of the forehead: x < 0 is the left hemisphere; 3 cm source-detector spacing
        xs = [-0.04, 0.04, 0.0][:pairs]
        n.probe.sourcePos3D = np.array([[x, 0.08, 0.02] for x in xs])
        n.probe.detectorPos3D = np.array([[x, 0.08, 0.05] for x in xs])
        n.probe.sourceLabels = np.array([f"S{i + 1}" for i in range(pairs)])
        n.probe.detectorLabels = np.array([f"D{i + 1}" for i in range(pairs)])
        for label in (0, 1):
            on = [(o, 1.0, 1.0) for o, y in events if y == label]
            n.stim.appendGroup()
            n.stim[-1].name = str(label)
            n.stim[-1].data = np.array(on)
        f.save()
    return events
