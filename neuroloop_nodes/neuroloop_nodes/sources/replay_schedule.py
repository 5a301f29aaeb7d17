"""The replay node's recorded source as one schedule, whichever the parameters name (dataset, bag, XDF,
SNIRF): a module of its own, above sources/recorded.py and sources/files.py, which it joins."""

from __future__ import annotations

from neuroloop_nodes.recording.msgdefs import MessageDefinitions
from neuroloop_nodes.sources.files import file_schedule
from neuroloop_nodes.sources.recorded import Schedule, bag_schedule, dataset_schedule

__all__ = ["schedule_for"]


def schedule_for(c, log=lambda text: None) -> Schedule:
    """The schedule of the replay node's recorded source (``c``: FnirsReplayNodeConfig; not ``lsl``)."""
    if c.source in ("xdf", "snirf"):
        return file_schedule(c.source, c.recording, c.participant, c.window_stride, c.xdf_stream,
                             c.channel_map, log=log, decoder_artifact=c.decoder_artifact)
    if c.source == "dataset":
        return dataset_schedule(c.dataset_dir, c.interaction_task, c.participants, c.window_stride, c.max_lag_s,
                                c.publish_demonstrations, log)

    return bag_schedule(c.bag, MessageDefinitions().type_hash, log)
