# Which SNIRF channel feeds each of the decoder's eight feature channels (fnirs_replay, source: snirf,
# parameter snirf_channel_map). Names as MNE-Python names a SNIRF file's channels after conversion to
# haemoglobin: "S<source>_D<detector> hbo" / "... hbr". Every feature channel exactly once.
channels:
  L_O_DSI: S1_D1 hbo
  L_D_DSI: S1_D1 hbr
  L_O_DSphi: S2_D2 hbo
  L_D_DSphi: S2_D2 hbr
  R_O_DSI: S3_D3 hbo
  R_D_DSI: S3_D3 hbr
  R_O_DSphi: S4_D4 hbo
  R_D_DSphi: S4_D4 hbr
