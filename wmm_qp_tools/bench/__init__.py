"""Per-tick latency benchmark: ``wmm-qp bench``.

One run, one machine, every candidate interleaved:

- the workload: sensor readings recorded from real closed-loop runs of the bench task at
  1 kHz (MuJoCo plant, hqp on daqp-hier): from its start (the FEAE configuration) with a
  push and the 31 N payload brought into the first second, and from q0 with a 10 N
  payload and a push (joint 2 near its headroom). Replayed in order, so every
  candidate sees the same readings, hence the same force estimates and references;
- ``full_tick``: the loop's own tick (``Pipeline.control_tick``: guard, observer,
  admittance, reference, controller, command; what a run's ``tick_time_us`` times) of
  ``pinv`` and of ``hqp`` and ``wqp`` on every installed backend, over a replay plant;
- ``phases``: the ``hqp`` tick split into observer, admittance and reference,
  kinematics, static-torque derivative, FEAE, bounds, objectives, solve and the rest
  (the pipeline's and the controller's own calls wrapped on the instance, time
  exclusive of the wrapped calls nested in them);
- ``single_level``: mink's ``solve_ik`` (FrameTask + PostureTask, ConfigurationLimit,
  VelocityLimit; daqp and proxqp) against our stack on the peers' problems: ``peer2``
  the strict two-level one (end effector, then ||dq||^2) and ``wqp`` the weighted one,
  both with joint position, speed and wheel-speed bounds, from q to dq;
- ``floor``: daqp's hierarchical call alone on the arrays the hqp/daqp-hier tick handed it
  (what the tick costs beyond the QP);
- ``peer_env`` (``--peer-env DIR``): PlaCo's kinematics solver on the peers' strict
  two-level problem, and mink's ``solve_ik`` again as the yardstick, timed in another
  environment (PlaCo pins pinocchio 3.x) by ``peer_script.py``; their passes take their
  places in the same random rounds (the two processes alternate, never time at once),
  and ``peer_commands`` compares PlaCo's dq with peer2/daqp-hier's tick by tick;
- ``rtf``: the closed-loop real-time factor of the task at 1 kHz, recording on and off;
- ``long_ticks``: consecutive ``hqp`` full ticks, counting those over 1 ms (of wall time,
  and of the thread's own CPU time: the rest waited for a core).

Timing: ``time.perf_counter_ns`` around each tick; candidates run in rounds, each round
one pass over the replay, in a random order drawn anew each round (a fixed order biases
the candidates by their place in it); the first tick of a candidate's pass follows
another library's work and is cold for every library: it is reported apart (``cold``)
and left out of the warm statistics. One untimed warm-up round; ``gc.collect()`` before
and the collector off during every timed pass (not in ``long_ticks``, which measures the
loop as it runs, collector on, and counts the ticks a collection fell into).
"""
