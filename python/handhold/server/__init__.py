"""The design tool and viewer back end: ``handhold design`` and ``handhold view``.

:mod:`~handhold.server.session` holds what one launch works on (the folder it is confined
to, the smart object, the mesh and its analysis, the live grasp preview);
:mod:`~handhold.server.app` the Starlette app and its guard (launch token in every path,
Host and Origin checks, body cap); :mod:`~handhold.server.launch` starts uvicorn on
127.0.0.1; :mod:`~handhold.server.convert` turns smart objects into JSON for the page and
back. The page itself is ``web/`` (TypeScript + three.js), built into ``static/``.

Decisions where the issue is silent (more in :mod:`~handhold.server.session`):

* The token is the first path segment (``/TOKEN/``), not a cookie or a query parameter:
  relative asset and API URLs carry it by themselves, and a cookie would be sent to every
  port of 127.0.0.1.
* "Uploads" are the request bodies the page sends (saves, preview requests): one cap
  (:data:`MAX_BODY_BYTES`) for all; there is no endpoint that writes arbitrary files.
* ``static/`` is built by ``make web`` and not committed (it is a build product); a wheel
  built after ``make web`` ships it (``pyproject.toml`` includes it).
* The live preview grasps with the whole object as obstacle (as ``handhold grasp``), for
  the first hand of the set (left or right), and shows the hand by sending 16 skin
  matrices: the page skins the mesh it got once per hand size.
* Run events in a glTF are read from ``extras.events`` (``[{"name", "time"}]``) on the
  asset, a scene or an animation: the exporter of the scripts work should write them so.
"""

from handhold.server.app import MAX_BODY_BYTES, create_app, new_token
from handhold.server.launch import running, serve
from handhold.server.session import Session

__all__ = ["MAX_BODY_BYTES", "Session", "create_app", "new_token", "running", "serve"]
