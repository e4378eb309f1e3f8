"""The operator's console: a system run live, paced to the wall clock, behind a browser panel.

- :mod:`.commands`: the operator's actions, checked, and the queue the stepping thread drains;
- :mod:`.state`: what the operator asked for, and the controller inputs it gives (the gates of
  disarm and emergency stop);
- :mod:`.session`: the stepping thread (the master's run, paced, commands applied at the next
  communication step, samples into a ring buffer) and the run record;
- :mod:`.ring`: the ring buffer the plots read;
- :mod:`.replay`: the operator's actions as a system file of events that ``ccpp-cosim run``
  replays;
- :mod:`.access`: the token, the one controlling client, its liveness;
- :mod:`.panel` and :mod:`.server`: the Bokeh page and its server.
"""
