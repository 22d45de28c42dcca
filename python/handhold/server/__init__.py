"""The design tool and viewer back end: ``handhold design`` and ``handhold view``.

:mod:`~handhold.server.session` holds what one launch works on (the folder it is confined
to, the smart object, the mesh and its analysis, the live grasp preview);
:mod:`~handhold.server.app` the Starlette app and its guard (launch token in every path,
Host and Origin checks, body cap); :mod:`~handhold.server.launch` starts uvicorn on
127.0.0.1; :mod:`~handhold.server.convert` turns smart objects into JSON for the page and
back. The page itself is ``web/`` (TypeScript + three.js), built into ``static/``.
"""

from handhold.server.app import MAX_BODY_BYTES, create_app, new_token
from handhold.server.launch import running, serve
from handhold.server.session import Session

__all__ = ["MAX_BODY_BYTES", "Session", "create_app", "new_token", "running", "serve"]
