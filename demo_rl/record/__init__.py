"""Recording: the keyboard bridge of the recording page and the mapping from held keys to actions.

* :mod:`demo_rl.record.keymap` -- held keys → car/drone action, key-state vectors, shortcut keys.
* :mod:`demo_rl.record.keybridge` -- websocket server receiving held keys from the page, driver arbitration.
* :mod:`demo_rl.record.page` -- installs ``web/keys.js`` into every viser client with a per-client token.
"""
