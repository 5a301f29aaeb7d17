"""A decoder from the decoder node's parameters: loaded from an artifact, made by its registered
factory, or trained at start (decoders/training.py). Above the registry and the training code,
which it joins."""

from __future__ import annotations

from neuroloop_nodes.configbase import ConfigError
from neuroloop_nodes.decoders.protocol import ConfiguredFactory, DatasetTrainedFactory, Decoder, TrainedFactory
from neuroloop_nodes.decoders.registry import ENTRY_POINT_GROUP, available, factory_of, load_artifact, \
    read_artifact_meta
from neuroloop_nodes.decoders.training import train_decoder_without
from neuroloop_nodes.defaults import INTERACTION_TASK

__all__ = ["build"]


def build(name: str, granularity: str, artifact: str = "", params: dict | None = None, train_dataset: str = "",
          train_task: str = INTERACTION_TASK, train_exclude: str = "", log=lambda text: None):
    """A decoder from the decoder node's parameters; ConfigError names the parameter at fault.

    - ``artifact`` given: loaded (its recorded decoder name must be ``name``);
    - else the factory registered as ``name`` is called as ``factory(granularity=..., **params)``;
      if the decoder ``requires_artifact`` (it must be trained), it is trained on
      ``train_dataset``'s windows of ``train_task`` except the participants in ``train_exclude``,
      or refused naming 'artifact' and 'train_dataset'.
    """
    factory = factory_of(name)
    if factory is None:
        raise ConfigError(f"parameter 'decoder': unknown decoder {name!r}; registered: {', '.join(available())} "
                          f"(a plugin registers through the {ENTRY_POINT_GROUP!r} entry-point group)")
    if artifact:
        try:
            _, meta = read_artifact_meta(artifact)
            if meta.get("decoder") not in (None, name):
                raise ConfigError(f"parameter 'artifact': {artifact} holds a {meta.get('decoder')!r} decoder, "
                                  f"but parameter 'decoder' is {name!r}")
            return load_artifact(artifact)
        except (FileNotFoundError, KeyError, ValueError) as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"parameter 'artifact': {exc}") from None
    kwargs = dict(params or {})
    must_train = isinstance(factory, TrainedFactory) and bool(factory.requires_artifact)
    if isinstance(factory, DatasetTrainedFactory):  # fitted from a dataset's sessions, not from (X, y)
        if not train_dataset:
            raise ConfigError(f"parameter 'artifact' is empty, and decoder {name!r} must be trained: give "
                              f"its artifact (for per_participant the bundle ./nl up's prepare step made, "
                              f"data/decoders/*_per_participant) or parameter 'train_dataset'")
        log(f"training decoder {name!r} ({granularity}, {kwargs}) on {train_dataset} ({train_task})")
        return factory.train_from_dataset(train_dataset, train_task, granularity, kwargs)
    if kwargs and isinstance(factory, ConfiguredFactory):  # built-ins take their settings as one typed config
        try:
            kwargs = {"config": factory.config_class.from_dict(kwargs, where="decoder_params")}
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"parameter 'decoder_params': {exc}") from None
    if must_train and not train_dataset:
        raise ConfigError(f"parameter 'artifact' is empty, and decoder {name!r} must be trained: give a trained "
                          f"artifact (./nl decoders train ...) or parameter 'train_dataset' (a dataset to train "
                          f"it on at start)")
    try:
        dec = factory(granularity=granularity, **kwargs)
    except TypeError as exc:
        raise ConfigError(f"parameter 'decoder_params': decoder {name!r} cannot be made with "
                          f"{sorted((params or {}))}: {exc}") from None
    if not isinstance(dec, Decoder):
        raise ConfigError(f"parameter 'decoder': {name!r} made a {type(dec).__name__}, which lacks the Decoder "
                          f"protocol (name, granularity, decode, decode_batch; decoders/protocol.py)")
    if must_train:
        held = {p.strip().zfill(3) for p in train_exclude.split(",") if p.strip()}
        log(f"training decoder {name!r} ({granularity}) on {train_dataset} ({train_task}), without {sorted(held)}")
        try:
            dec = train_decoder_without(train_dataset, train_task, granularity, held, decoder=name,
                                        decoder_params=kwargs)
        except (FileNotFoundError, ValueError) as exc:
            raise ConfigError(f"parameter 'train_dataset': {exc}") from None
    return dec
