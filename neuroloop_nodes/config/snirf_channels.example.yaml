# Which SNIRF channel feeds each feature channel (fnirs_replay, source: snirf or xdf, parameter
# channel_map; ./nl decoders train --recordings --channel-map). Names as MNE-Python names a SNIRF file's
# channels after conversion to haemoglobin: "S<source>_D<detector> hbo" / "... hbr" (for XDF: a channel's
# label or 0-based index). The keys are the montage: these eight are the fNIRS2RL device's, which the
# default decoders were trained on; `./nl inspect FILE --map-template MAP.yaml` writes a map of your own
# device's channels (then train a decoder on your recordings: docs/guide.md).
# The example is refused as it is (its SNIRF names match some files by accident): copy it, edit the
# names, and delete the next line.
example: true
channels:
  L_O_DSI: S1_D1 hbo
  L_D_DSI: S1_D1 hbr
  L_O_DSphi: S2_D2 hbo
  L_D_DSphi: S2_D2 hbr
  R_O_DSI: S3_D3 hbo
  R_D_DSI: S3_D3 hbr
  R_O_DSphi: S4_D4 hbo
  R_D_DSphi: S4_D4 hbr
