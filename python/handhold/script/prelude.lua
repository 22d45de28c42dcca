-- Handhold's Lua sandbox and script API (trusted code, run once per script runtime).
--
-- This chunk runs with the full standard library in a fresh Lua 5.4 state that holds one
-- script. It keeps what it needs as locals (debug.sethook, the real coroutine functions),
-- builds the script's environment -- only Handhold's API and the safe parts of the base,
-- string, table, math and utf8 libraries -- and removes every dangerous global from the
-- state itself. It returns `build(host, clock, source, chunkname, limits)`, which compiles
-- the script (text only: never bytecode) into a coroutine and returns the functions
-- Python drives it with. The script never sees `host` (the Python side) or `clock`.

local sethook, getinfo, traceback = debug.sethook, debug.getinfo, debug.traceback
local co_create, co_resume, co_yield = coroutine.create, coroutine.resume, coroutine.yield
local co_status, co_running, co_close = coroutine.status, coroutine.running, coroutine.close
local co_isyieldable = coroutine.isyieldable
local load, pcall, xpcall, error, type, select = load, pcall, xpcall, error, type, select
local setmetatable, getmetatable, rawget, rawset = setmetatable, getmetatable, rawget, rawset
local pairs, ipairs, next, tostring, tonumber = pairs, ipairs, next, tostring, tonumber
local s_format, s_gsub, s_rep, s_find, s_gmatch = string.format, string.gsub, string.rep, string.find, string.gmatch
local s_match = string.match
local t_pack, t_unpack, t_concat, t_insert = table.pack, table.unpack, table.concat, table.insert
local m_floor, math_randomseed = math.floor, math.randomseed

-- ---- the safe libraries -------------------------------------------------------------

local function copy(lib, except)
  local out = {}
  for k, v in pairs(lib) do
    if not (except and except[k]) then out[k] = v end
  end
  return out
end

-- Lua patterns backtrack: ('a'):rep(1e5):find(('.-'):rep(12) .. 'b') runs for years
-- inside one C call, where no instruction hook can stop it. Refuse a search whose worst
-- case -- subject length to the power (1 + number of quantifiers), times the pattern's
-- length -- passes this bound.
local MAX_PATTERN_COST = 1e8

local function guarded(name, f)
  return function(s, p, init, plain)
    if name == "find" and plain then return f(s, p, init, plain) end
    local ss, ps = tostring(s), tostring(p)
    local _, q = s_gsub(s_gsub(ps, "%%.", ""), "[%*%+%-]", "")
    local cost = (#ss + 1) * (#ps + 1) * (#ss + 1) ^ q
    if cost > MAX_PATTERN_COST then
      error(s_format("string.%s: the pattern %q has %d repetition%s and the subject is %d bytes: "
        .. "too slow to search (use a simpler pattern, a shorter string, or string.find with plain = true)",
        name, #ps > 40 and ps:sub(1, 40) .. "..." or ps, q, q == 1 and "" or "s", #ss), 0)
    end
    return f(s, p, init, plain)
  end
end

local safe_string = copy(string, { dump = true })
for _, name in ipairs({ "find", "match", "gmatch", "gsub" }) do
  safe_string[name] = guarded(name, string[name])
end
-- Methods on strings (("x"):rep(3)) go through the string metatable: point it at the safe
-- copy and lock it, so ("").dump and getmetatable("").__index reach nothing else.
local string_mt = getmetatable("")
string_mt.__index = safe_string
string_mt.__metatable = false
string.dump = nil

-- Nothing dangerous stays reachable in the state, whatever leaks.
for _, name in ipairs({ "io", "os", "debug", "package", "require", "load", "loadfile", "dofile",
  "collectgarbage", "loadstring" }) do
  _G[name] = nil
end

-- ---- build ------------------------------------------------------------------------

return function(host, clock, source, chunkname, limits)
  local budget = limits.instructions
  local every = limits.hook_every
  local wall_s = limits.wall_s
  local used, deadline, killed = 0, math.huge, nil
  local main -- the script's coroutine
  local src_name = "@" .. chunkname
  local TOKEN = {} -- marks the yields of Handhold's waits

  local last_line -- the script's line at the latest hook, for errors without a position

  -- A tail call (`return Human:Reach(x)`) replaces the script's frame with the called
  -- API function's, so no frame is left to give the line. It is then the first line at
  -- or after the latest hook's that returns a call of that function (`api`, the name the
  -- message starts with), or any call.
  local lines -- the script's source lines, split when first needed
  local function tail_line(api)
    if not lines then
      lines = {}
      for l in s_gmatch(source .. "\n", "([^\n]*)\n") do lines[#lines + 1] = l end
    end
    local want = api and ("[%.:]%s*" .. api .. "%s*[%(\"'{]") or "[%w_%]%)]%s*[%(\"'{]"
    for pass = 1, 2 do
      for i = (pass == 1 and last_line or 1), #lines do
        local after = s_match(lines[i], "^.-%f[%w_]return%f[^%w_](.*)$")
        if after and s_find(after, want) then return i end
      end
    end
    return last_line
  end

  -- "chunk:line: " of the innermost frame that runs the script's own code.
  local function where(co, message)
    local api = message and s_match(message, "^(%u[%w_]*):")
    local tail = false -- the frame just inside this one was tail-called from the script
    for level = (co and 0 or 2), 200 do
      local info
      if co then info = getinfo(co, level, "Slt") else info = getinfo(level, "Slt") end
      if not info then break end
      if info.source == src_name and (info.currentline or -1) > 0 then
        local line = tail and api and tail_line(api)
        return s_format("%s:%d: ", chunkname, line or info.currentline)
      end
      tail = info.istailcall
    end
    local line = tail and tail_line(api)
    if line then return s_format("%s:%d: ", chunkname, line) end
    return chunkname .. ": "
  end

  local function fail(message)
    error(where(nil, message) .. message, 0)
  end

  local function kill(message)
    killed = where(nil, message) .. message
    error(killed, 0)
  end

  local function hook()
    if killed then error(killed, 0) end
    local info = getinfo(2, "Sl")
    if info and info.source == src_name then last_line = info.currentline end
    used = used + every
    if used > budget then
      kill(s_format("stopped: more than %d instructions in one simulation step (an endless loop?)", budget))
    end
    if clock() > deadline then
      kill(s_format("stopped: ran for more than %.2f s of CPU time in one simulation step", wall_s))
    end
  end

  -- One library call on a long string (s:upper() of 16 MiB) takes milliseconds between two
  -- instructions: such calls check the clock themselves, before they run.
  local LONG = 1 << 16
  local function check_wall()
    if killed then error(killed, 0) end
    if clock() > deadline then
      kill(s_format("stopped: ran for more than %.2f s of CPU time in one simulation step", wall_s))
    end
  end
  local script_string = {}
  for k, f in pairs(safe_string) do
    if k == "rep" then
      script_string[k] = function(s, n, sep)
        if type(n) == "number" and type(s) == "string" and #s * n > LONG then check_wall() end
        return f(s, n, sep)
      end
    elseif k ~= "len" and k ~= "char" then
      script_string[k] = function(s, ...)
        if type(s) == "string" and #s > LONG then check_wall() end
        return f(s, ...)
      end
    else
      script_string[k] = f
    end
  end
  string_mt.__index = script_string

  local function rethrow_if_killed(...)
    if killed then error(killed, 0) end
    return ...
  end

  -- ---- base library, with the escapes closed ------------------------------------------

  local env = {
    assert = assert, error = error, ipairs = ipairs, next = next, pairs = pairs,
    rawequal = rawequal, rawget = rawget, rawlen = rawlen, rawset = rawset, select = select,
    tonumber = tonumber, tostring = tostring, type = type, _VERSION = _VERSION,
    string = script_string, table = copy(table), math = copy(math, { randomseed = true }),
    utf8 = copy(utf8),
  }
  math_randomseed(limits.seed)

  env.getmetatable = getmetatable
  env.setmetatable = function(t, mt)
    if type(mt) == "table" and rawget(mt, "__gc") ~= nil then
      fail("setmetatable: __gc metamethods are not allowed in scripts (they would run outside the script's limits)")
    end
    return setmetatable(t, mt)
  end
  env.pcall = function(f, ...) return rethrow_if_killed(pcall(f, ...)) end
  env.xpcall = function(f, handler, ...)
    return rethrow_if_killed(xpcall(f, function(e)
      if killed then return killed end
      return handler(e)
    end, ...))
  end

  local function new_coroutine(f)
    if type(f) ~= "function" then fail("coroutine.create: expected a function") end
    local co = co_create(f)
    sethook(co, hook, "", every) -- the hook of a thread is its own: every coroutine gets one
    return co
  end
  env.coroutine = {
    create = new_coroutine,
    resume = function(co, ...) return rethrow_if_killed(co_resume(co, ...)) end,
    wrap = function(f)
      local co = new_coroutine(f)
      return function(...)
        local r = t_pack(co_resume(co, ...))
        if killed then error(killed, 0) end
        if not r[1] then error(r[2], 0) end
        return t_unpack(r, 2, r.n)
      end
    end,
    yield = function(...)
      if co_running() == main then
        fail("coroutine.yield in the script's own body: wait with WaitUntilEvent, WaitAndReceiveEvent, Wait or an action's :Wait()")
      end
      return co_yield(...)
    end,
    status = co_status, running = co_running, isyieldable = co_isyieldable, close = co_close,
  }

  local printed = 0
  env.print = function(...)
    local n = select("#", ...)
    local parts = {}
    for i = 1, n do parts[i] = tostring((select(i, ...))) end
    printed = printed + 1
    if printed <= limits.max_prints then
      local t0 = clock()
      host("print", t_concat(parts, "\t"):sub(1, 2000))
      deadline = deadline + (clock() - t0)
    end
  end

  -- ---- calling Python -----------------------------------------------------------------

  -- host(op, ...) returns true, results... or false, message; a false becomes a script
  -- error at the script's line.
  -- The time limit is the script's own: time spent in Handhold's side (an IK solve
  -- for a reach) moves the deadline on.
  local function call(op, ...)
    local t0 = clock()
    local r = t_pack(host(op, ...))
    deadline = deadline + (clock() - t0)
    if not r[1] then fail(r[2]) end
    return t_unpack(r, 2, r.n)
  end

  -- ---- handles: humans, objects, their parts, actions, claims ---------------------------

  local Ref = {} -- a named part of an object: position, hand target, animation, slot ...
  Ref.__index = Ref
  Ref.__metatable = "locked"
  Ref.__tostring = function(r) return s_format("%s.%s", r.object, r.name) end

  local objects, humans, actions = {}, {}, {}
  local Event = {}

  local function is_ref(v, kind)
    return type(v) == "table" and getmetatable(v) == "locked" and rawget(v, "kind") == (kind or rawget(v, "kind")) and rawget(v, "object") ~= nil
  end

  local ActionMT = { __metatable = "locked" }
  local ActionMethods = {}
  ActionMT.__index = ActionMethods
  ActionMT.__tostring = function(a) return s_format("action %d (%s)", a.id, a.verb) end
  local function action(id, verb)
    local a = setmetatable({ id = id, verb = verb, kind = "action" }, ActionMT)
    actions[id] = a
    return a
  end
  function ActionMethods:Status() return (call("action_status", self.id)) end
  function ActionMethods:Reason() local _, why = call("action_status", self.id); return why end
  function ActionMethods:IsDone() return call("action_status", self.id) ~= "running" end

  local ClaimMT = { __metatable = "locked" }
  local ClaimMethods = {}
  ClaimMT.__index = ClaimMethods
  ClaimMT.__tostring = function(c) return s_format("claim %d on %s.%s", c.id, c.object, c.target) end
  function ClaimMethods:Release() call("release_claim", self.id) end
  function ClaimMethods:State() return (call("claim_state", self.id)) end
  function ClaimMethods:Occupy() call("occupy", self.id) end

  local object -- forward
  -- A method of a handle: Human:WalkTo(x) and the paper's Human.WalkTo(x) both work.
  local function method(methods, t, k)
    local m = methods[k]
    if not m then return nil end
    return function(a, ...)
      if a == t then return m(t, ...) end
      return m(t, a, ...)
    end
  end

  local human_methods = {}
  local function human(name)
    local h = humans[name]
    if h then return h end
    h = setmetatable({ kind = "human", name = name }, {
      __metatable = "locked",
      __tostring = function() return name end,
      __index = function(t, k)
        local m = method(human_methods, t, k)
        if m then return m end
        if k == "Position" then return { call("human_position", name) } end
        return nil
      end,
      __newindex = function(_, k) fail(s_format("%s.%s: a human has no attributes to set", name, tostring(k))) end,
    })
    humans[name] = h
    return h
  end

  local function place(v, verb)
    -- A target for walking or looking: a position, a hand target, an object, a human, {x, y, z}.
    if is_ref(v) then return rawget(v, "kind"), rawget(v, "object"), rawget(v, "name") end
    if type(v) == "table" and getmetatable(v) == "locked" and rawget(v, "kind") == "object" then
      return "object", rawget(v, "name"), ""
    end
    if type(v) == "table" and getmetatable(v) == "locked" and rawget(v, "kind") == "human" then
      return "human", rawget(v, "name"), ""
    end
    if type(v) == "table" and type(v[1]) == "number" and type(v[2]) == "number" and type(v[3]) == "number" then
      return "point", s_format("%.17g %.17g %.17g", v[1], v[2], v[3]), ""
    end
    fail(s_format("%s: expected a position, a hand target, an object or {x, y, z}, got %s", verb, tostring(v)))
  end

  local function hand_of(v, verb)
    if v == "left" or v == "right" then return v end
    if is_ref(v, "handTarget") then return rawget(v, "hand") end
    fail(s_format("%s: expected \"left\", \"right\" or a hand target, got %s", verb, tostring(v)))
  end

  local function target_of(v, verb)
    if not is_ref(v, "handTarget") then
      fail(s_format("%s: expected a hand target (like Wheel.LeftHand), got %s", verb, tostring(v)))
    end
    return rawget(v, "object"), rawget(v, "name"), rawget(v, "hand")
  end

  function human_methods.WalkTo(h, where_to)
    local kind, obj, name = place(where_to, "WalkTo")
    return action(call("walk_to", h.name, kind, obj, name), "WalkTo")
  end
  function human_methods.LookAt(h, what)
    local kind, obj, name = place(what, "LookAt")
    return action(call("look_at", h.name, kind, obj, name), "LookAt")
  end
  function human_methods.Reach(h, target, hand)
    local obj, name, own = target_of(target, "Reach")
    return action(call("reach", h.name, obj, name, hand and hand_of(hand, "Reach") or own), "Reach")
  end
  function human_methods.NewReachTarget(h, target, hand)
    local obj, name, own = target_of(target, "NewReachTarget")
    return action(call("new_reach_target", h.name, obj, name, hand and hand_of(hand, "NewReachTarget") or own), "NewReachTarget")
  end
  -- Grasp(Wheel.RimLeft [, hand]): close a hand on a grasp region (hand: the region's own).
  function human_methods.Grasp(h, region, hand)
    if not is_ref(region, "graspRegion") then
      fail("Grasp: expected a grasp region (like Wheel.RimLeft), got " .. tostring(region))
    end
    return action(call("grasp", h.name, rawget(region, "object"), rawget(region, "name"),
      hand and hand_of(hand, "Grasp") or ""), "Grasp")
  end
  function human_methods.Release(h, hand)
    return action(call("release", h.name, hand_of(hand, "Release")), "Release")
  end
  local function claim_args(what, verb)
    if is_ref(what, "slot") or is_ref(what, "handTarget") then
      return rawget(what, "object"), rawget(what, "kind"), rawget(what, "name")
    end
    fail(s_format("%s: expected a slot or a hand target (like Wheel.operator), got %s", verb, tostring(what)))
  end
  local function claim_handle(id, obj, target)
    return setmetatable({ id = id, object = obj, target = target, kind = "claim" }, ClaimMT)
  end
  function human_methods.TryClaim(h, what)
    local obj, kind, name = claim_args(what, "TryClaim")
    local id, why = call("try_claim", h.name, obj, kind, name)
    if not id then return nil, why end
    return claim_handle(id, obj, name)
  end

  -- ---- objects ------------------------------------------------------------------------

  local object_methods = {}
  function object_methods.StartAnim(o, anim)
    local name = anim
    if is_ref(anim, "animation") then name = rawget(anim, "name") end
    if type(name) ~= "string" then fail("StartAnim: expected an animation (Wheel.Turn or \"Turn\"), got " .. tostring(anim)) end
    call("start_anim", o.name, name)
  end
  function object_methods.Get(o, attribute) return (call("get_attribute", o.name, attribute)) end
  function object_methods.Set(o, attribute, value) call("set_attribute", o.name, attribute, value) end
  function object_methods.FreeSlots(o, activity)
    local list = {}
    for name in s_gmatch(call("free_slots", o.name, activity or ""), "[^\n]+") do
      list[#list + 1] = o[name]
    end
    return list
  end

  -- object(name [, lazy]): the handle of an object. Its parts are described (one call to
  -- Python) when first used; `lazy` defers that for objects a query named (a query can
  -- name hundreds, and a script looks at a few). object_parts[name] are its parts so far.
  local object_parts = {}
  function object(name, lazy)
    local o = objects[name]
    if o then return o end
    local parts, described = {}, false
    local function describe()
      if described then return parts end
      described = true
      for kind, part, hand in s_gmatch(call("describe", name), "(%S+) (%S+) (%S+)\n") do
        if kind == "property" then
          parts[part] = "property"
        elseif parts[part] == nil then -- a part a query made first keeps its handle
          parts[part] = setmetatable({ kind = kind, object = name, name = part, hand = hand ~= "-" and hand or nil }, Ref)
        end
      end
      return parts
    end
    if not lazy then describe() end
    o = setmetatable({ kind = "object", name = name }, {
      __metatable = "locked",
      __tostring = function() return name end,
      __index = function(t, k)
        local m = method(object_methods, t, k)
        if m then return m end
        local p = describe()[k]
        if p ~= nil and p ~= "property" then return p end
        if type(k) ~= "string" then return nil end
        return (call("get_attribute", name, k, "maybe"))
      end,
      __newindex = function(_, k, v)
        if type(k) ~= "string" then fail("an attribute name is a string") end
        local p = describe()[k]
        if p ~= nil and p ~= "property" then
          fail(s_format("%s.%s is a %s, not an attribute that can be set", name, k, p.kind))
        end
        if type(v) ~= "boolean" and type(v) ~= "number" and type(v) ~= "string" then
          fail(s_format("%s.%s = %s: an attribute holds a boolean, a number or a string", name, k, tostring(v)))
        end
        call("set_attribute", name, k, v)
      end,
    })
    objects[name] = o
    object_parts[name] = parts
    return o
  end
  -- The handle of slot `slot` of object `name` (which the host just named), without
  -- describing the object.
  local function slot_of(name, slot)
    object(name, true)
    local parts = object_parts[name]
    local p = parts[slot]
    if p == nil then
      p = setmetatable({ kind = "slot", object = name, name = slot }, Ref)
      parts[slot] = p
    end
    return p
  end

  -- ---- event patterns and events --------------------------------------------------------

  local Pattern = { __metatable = "locked" }
  Pattern.__index = Pattern
  Pattern.__tostring = function(p)
    local f = {}
    for k, v in pairs(p.fields) do f[#f + 1] = k .. "=" .. tostring(v) end
    table.sort(f)
    return p.type .. "(" .. t_concat(f, ", ") .. ")"
  end
  local function pattern(t, fields) return setmetatable({ type = t, fields = fields }, Pattern) end
  local function is_pattern(v) return type(v) == "table" and rawget(v, "fields") ~= nil and getmetatable(v) == "locked" and rawget(v, "type") ~= nil end

  local function who(h, verb)
    if h == nil then return nil end
    if type(h) == "table" and rawget(h, "kind") == "human" then return rawget(h, "name") end
    if type(h) == "string" then return h end
    fail(s_format("%s: expected a human, got %s", verb, tostring(h)))
  end

  local function human_event(t)
    env[t] = function(h, hand)
      local f = { human = who(h, t) }
      if hand ~= nil then f.hand = hand_of(hand, t) end
      return pattern(t, f)
    end
  end
  for _, t in ipairs({ "WalkReached", "ReachReached", "GraspClosed", "Released", "LookStarted", "LookEnded", "ActionFailed" }) do
    human_event(t)
  end
  -- An object event: Pattern(Wheel.LeftHand), Pattern(Wheel, "LeftHand") or Pattern(Wheel).
  local function object_event(t, field)
    env[t] = function(what, name, extra)
      local f = {}
      if is_ref(what) then
        f.object, f[field] = rawget(what, "object"), rawget(what, "name")
        extra = name
      elseif type(what) == "table" and rawget(what, "kind") == "object" then
        f.object = rawget(what, "name")
        if name ~= nil then f[field] = tostring(name) end
      elseif what ~= nil then
        fail(s_format("%s: expected an object or one of its parts, got %s", t, tostring(what)))
      end
      if t == "ClaimChanged" and extra ~= nil then f.new = extra end
      return pattern(t, f)
    end
  end
  object_event("AttribChanged", "attribute")
  object_event("AnimStarted", "animation")
  object_event("AnimFinished", "animation")
  object_event("ClaimChanged", "target")
  env.UserEvent = function(name, fields)
    local f = { name = name }
    for k, v in pairs(fields or {}) do f[k] = v end
    return pattern("UserEvent", f)
  end
  env.ScriptFailed = function() return pattern("ScriptFailed", {}) end

  Event.__index = Event
  Event.__metatable = "locked"
  Event.__tostring = function(e)
    local f = {}
    for k, v in pairs(e) do if k ~= "type" then f[#f + 1] = k .. "=" .. tostring(v) end end
    table.sort(f)
    return e.type .. "(" .. t_concat(f, ", ") .. ")"
  end
  function Event.Is(e, p)
    if not is_pattern(p) then fail("Event:Is expects a pattern like AnimFinished(Wheel.Turn), got " .. tostring(p)) end
    if rawget(e, "type") ~= p.type then return false end
    for k, v in pairs(p.fields) do
      if rawget(e, k) ~= v then return false end
    end
    return true
  end

  -- ---- waiting --------------------------------------------------------------------------

  local function wait(mode, items, timeout, next_event)
    if co_running() ~= main then
      fail("waits are for the script's own body, not for a coroutine it created")
    end
    if timeout ~= nil and (type(timeout) ~= "number" or timeout < 0 or timeout ~= timeout) then
      fail("a timeout is a number of seconds >= 0, got " .. tostring(timeout))
    end
    local r = co_yield(TOKEN, mode, items, timeout, next_event)
    return r
  end

  local function event_of(t)
    if t == nil then return nil end
    return setmetatable(t, Event)
  end

  local function item(v, verb)
    if is_pattern(v) then return { kind = "event", type = v.type, fields = v.fields } end
    if type(v) == "table" and getmetatable(v) == "locked" and rawget(v, "kind") == "action" then
      return { kind = "action", id = rawget(v, "id") }
    end
    fail(s_format("%s: expected an event pattern (like WalkReached(Human)) or an action, got %s", verb, tostring(v)))
  end

  local function result_value(r)
    if r.event then return event_of(r.event) end
    if r.action then return actions[r.action] end
    return nil
  end

  -- WaitUntilEvent(pattern [, pattern ...] [, timeout_s]): the event, or nil at the timeout.
  env.WaitUntilEvent = function(...)
    local n = select("#", ...)
    local timeout
    if n > 0 and type((select(n, ...))) == "number" then timeout = select(n, ...); n = n - 1 end
    if n == 0 then fail("WaitUntilEvent: give at least one event pattern, like WalkReached(Human)") end
    local items = {}
    for i = 1, n do
      local v = select(i, ...)
      if not is_pattern(v) then fail("WaitUntilEvent: expected an event pattern (like WalkReached(Human)), got " .. tostring(v)) end
      items[i] = item(v, "WaitUntilEvent")
    end
    local r = wait("any", items, timeout, false)
    return result_value(r)
  end
  -- WaitAndReceiveEvent([timeout_s]): the next event about the script's human or objects.
  env.WaitAndReceiveEvent = function(timeout)
    local r = wait("any", {}, timeout, true)
    return result_value(r)
  end
  env.Wait = function(seconds)
    if type(seconds) ~= "number" then fail("Wait: expected a number of seconds, got " .. tostring(seconds)) end
    wait("time", {}, seconds, false)
  end
  local function list_items(list, verb)
    if type(list) ~= "table" then fail(verb .. ": expected a list {…} of event patterns and actions") end
    local items = {}
    for i, v in ipairs(list) do items[i] = item(v, verb) end
    if #items == 0 then fail(verb .. ": the list is empty") end
    return items
  end
  -- WaitAny({a, b, ...} [, timeout_s]): index and event or action of the first that happens.
  env.WaitAny = function(list, timeout)
    local r = wait("any", list_items(list, "WaitAny"), timeout, false)
    if r.index == nil then return nil end
    return r.index, result_value(r)
  end
  -- WaitAll({a, b, ...} [, timeout_s]): true and the events and actions, or false at the timeout.
  env.WaitAll = function(list, timeout)
    local r = wait("all", list_items(list, "WaitAll"), timeout, false)
    if not r.ok then return false end
    local values = {}
    for i, v in ipairs(r.values) do values[i] = result_value(v) end
    return true, values
  end
  function ActionMethods:Wait(timeout)
    local r = wait("any", { { kind = "action", id = self.id } }, timeout, false)
    if r.index == nil then return nil end
    return (call("action_status", self.id))
  end
  function human_methods.Claim(h, what, timeout)
    -- Wait until the slot or hand target is free, then claim it (nil at the timeout).
    local obj, kind, name = claim_args(what, "Claim")
    local id = call("try_claim", h.name, obj, kind, name)
    local start = call("now")
    while not id do
      local left
      if timeout then
        left = timeout - (call("now") - start)
        if left <= 0 then return nil end
      end
      wait("any", { { kind = "event", type = "ClaimChanged", fields = { object = obj, target = name, new = "free" } } }, left, false)
      id = call("try_claim", h.name, obj, kind, name)
    end
    return claim_handle(id, obj, name)
  end

  -- ---- the rest of the API --------------------------------------------------------------

  env.Now = function() return (call("now")) end
  env.SendEvent = function(name, fields)
    if type(name) ~= "string" then fail("SendEvent: expected an event name, got " .. tostring(name)) end
    local flat = {}
    for k, v in pairs(fields or {}) do
      if type(k) ~= "string" then fail("SendEvent: field names are strings") end
      if type(v) == "table" and rawget(v, "name") then v = rawget(v, "name") end
      flat[#flat + 1] = k
      flat[#flat + 1] = v
    end
    call("send_event", name, t_unpack(flat))
  end
  env.Object = function(name) call("describe", name); return object(name) end
  env.Human = nil
  -- Objects(property [, value]): the instances that have it, sorted by name.
  env.Objects = function(property, value)
    local list = {}
    for n in s_gmatch(call("objects_with", property, value), "[^\n]+") do list[#list + 1] = object(n, true) end
    return list
  end
  -- FreeSlots(activity [, near]): free slots of every object that offer the activity,
  -- nearest to `near` (a human) first.
  env.FreeSlots = function(activity, near)
    local list = {}
    local h = near and who(near, "FreeSlots") or ""
    for o, s in s_gmatch(call("free_slots_all", activity or "", h), "(%S+) (%S+)\n") do
      list[#list + 1] = slot_of(o, s)
    end
    return list
  end

  -- ---- compile and drive ----------------------------------------------------------------

  local bindings = limits.bindings
  for name, b in pairs(bindings) do
    local kind, target = b:match("^(%a+):(.+)$")
    if kind == "human" then env[name] = human(target) else env[name] = object(target) end
  end

  local f, err = load(source, src_name, "t", env)
  if not f then return nil, err end

  main = co_create(f)
  sethook(main, hook, "", every)

  local frame = -1
  -- step(result, n): resume the script in simulation step n; the instruction budget and
  -- the time limit start again at the first resume of each step.
  local function step(result, n)
    if killed then return "error", killed end
    if n ~= frame then frame = n; used = 0; deadline = clock() + wall_s end
    local r = t_pack(co_resume(main, result))
    if not r[1] then
      local msg = r[2]
      if type(msg) ~= "string" then msg = "error object " .. tostring(msg) end
      -- An error raised inside the prelude (a stack overflow met in the hook) loses the
      -- prelude's own position; one without a position (memory) gets the script's line.
      msg = s_gsub(msg, "^%(handhold%):%d+: ", "")
      if not s_find(msg, chunkname .. ":", 1, true) then
        local at = where(main, msg)
        if at == chunkname .. ": " and last_line then at = s_format("%s:%d: ", chunkname, last_line) end
        msg = at .. msg
      end
      return "error", msg
    end
    if co_status(main) == "dead" then return "done" end
    if r[2] ~= TOKEN then return "error", chunkname .. ": the script yielded outside a wait" end
    return "wait", r[3], r[4], r[5], r[6]
  end


  local function mkevent(t) return t end

  return step
end
