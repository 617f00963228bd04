"""Recording keyboard demonstrations in the browser (``demo-rl record``), assisting an agent (``record --assist``)
and watching one drive (``demo-rl watch``).

In data-flow order:

* :mod:`demo_rl.record.config` -- :class:`RecorderConfig` (the session's settings), cleaning of user text.
* :mod:`demo_rl.record.recorder` -- :class:`Recorder` / :func:`run_recorder`: start the page, the key bridge and
  the loop; stop them cleanly.
* :mod:`demo_rl.record.session` -- the loop thread that owns the env and the demo file (commands, stepping,
  episodes, page updates).
* :mod:`demo_rl.record.pilot` -- who drives each step: the keyboard, an agent, or an agent the person takes the
  wheel from; :mod:`demo_rl.record.agents` opens them, :mod:`demo_rl.record.agent_session` is the loop's agent part.
* :mod:`demo_rl.record.ghost` -- ``watch``'s lockstep ghost and the heuristic's time per map.
* :mod:`demo_rl.record.agent_hud` -- the agent's HUD rows (action bars) and ``watch``'s controls.
* :mod:`demo_rl.record.scene` -- the top-down maze, vehicle and lidar drawn with viser scene primitives.
* :mod:`demo_rl.record.panel` -- each tab's side panel: HUD, controls, role.
* :mod:`demo_rl.record.commands` -- the commands the widgets, shortcut keys and scripts send to the loop.
* :mod:`demo_rl.record.timing` -- the fixed-rate tick clock and its rate / jitter statistics.
* :mod:`demo_rl.keymap` -- held keys → car/drone action, key-state vectors, shortcut keys.
* :mod:`demo_rl.record.keybridge` -- websocket server receiving held keys from the page, driver arbitration,
  the Origin / token / frame-size / rate checks (protocol, settings and origins in :mod:`demo_rl.record.keyproto`).
* :mod:`demo_rl.record.page` -- installs ``web/keys.js`` (package data) into every viser client with a
  per-client token, and closes viser connections from foreign origins.
"""
