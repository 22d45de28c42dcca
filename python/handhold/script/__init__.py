"""Behaviour scripts: Lua 5.4 in a sandbox (or trusted Python generators) that sequence
virtual humans and smart objects with events, as in the paper's Figure 5.

- :mod:`handhold.script.sandbox`: one script in its own Lua state, with its limits
  (:class:`ScriptLimits`) and :func:`check_syntax`.
- :mod:`handhold.script.api`: the API's Python side (:class:`ScriptHost`).
- :mod:`handhold.script.runner`: :class:`ScriptRunner` runs many scripts on a simulation.
- :mod:`handhold.script.scenefile`: the scene file that ``handhold run`` reads.

The waits and the delivery of events are :class:`handhold.sim.Scheduler`'s. The Lua API is
documented in ``docs/scripting.md``.
"""

from handhold.script.sandbox import LuaScript, ScriptLimits, check_syntax

__all__ = ["LuaScript", "ScriptLimits", "check_syntax"]
