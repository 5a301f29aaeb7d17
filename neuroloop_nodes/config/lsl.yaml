# The live path over Lab Streaming Layer: overrides of loop.yaml (NEUROLOOP_SOURCE=lsl ./nl up
# merges them and launches loop_lsl.graph.yaml, which adds the lsl_player process).
# lsl_player streams the replayed participant's recorded session as an LSL outlet (a stand-in
# for a device, recorded timing and bursts); fnirs_replay (source: lsl) cuts it into windows
# live and tags each with the online robot step it reacts to (haemodynamic_delay_s before the
# window's end, on the loop clock); decoder and learner are unchanged. A live stream brings no
# demonstrations, so the learner goes online at once. All LSL traffic stays on loopback
# (config/lsl_api.cfg). For a real device: drop lsl_player and set lsl_stream to its name.
# The live path keeps the settings it was measured with (docs/results/lsl): a recorded session does
# not react to the robot, so loop.yaml's closed-loop rule (the causal participant's continuous
# action error) does not apply to it.
/**:
  ros__parameters:
    granularity: binary
    feedback.mode: decoded         # the live windows react to the robot's own steps: the point of this path
fnirs_replay:
  ros__parameters:
    source: lsl
    participant_model: recorded    # the generator v2 data: no simulated participant on this path
    participants: "001"            # the streamed participant; the decoder is trained on the others
    lsl_stream: NeuroLoop-fNIRS
    rate_factor: 1.0               # the stream runs at real time (a device)
    publish_demonstrations: false
    haemodynamic_delay_s: 5.0      # a window shows the response to the action this long before its end
lsl_player:
  ros__parameters:
    dataset_dir: ""                # filled in by ./nl up (the run's dataset)
    participant: "001"             # filled in by ./nl up (the replayed participant)
    stream_name: NeuroLoop-fNIRS
    rate_factor: 1.0
    burst: 7                       # the Imagent sends about 7 samples at once
    repeat: 0                      # loop the session until the graph stops
decoder:
  ros__parameters:
    decoder: mlp                   # one model for the live person (a window's recording time is on the LSL clock)
    decoder_params: ""
learner:
  ros__parameters:
    demo_wait_s: 0.0               # no demonstrations from a live stream: online at once
    feedback.wait_s: 8.0           # > haemodynamic delay + window completion (~1.4 s in bursts) + decode
    feedback.credit: forward_fill
    augmentation.online_centre: false
    augmentation.q_bonus_on_relabelled: true
