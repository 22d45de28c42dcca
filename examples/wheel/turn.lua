-- The paper's Figure 5 in Lua, with both hands on the rim and the wheel claimed while in
-- use: walk to the wheel, reach the rim, turn it, keep the hands on the rim, mark it turned,
-- then step back to where the human came from and leave the wheel to the next.
local home = Human.Position
local claim = Human:Claim(Wheel.operator)
Human:WalkTo(Wheel.FrontPosition)
WaitUntilEvent(WalkReached(Human))
Human:Reach(Wheel.LeftHand)
Human:Reach(Wheel.RightHand)
WaitAll({ReachReached(Human, "left"), ReachReached(Human, "right")})
Wheel:StartAnim(Wheel.Turn)
repeat
  Event = WaitAndReceiveEvent()
  if Event:Is(AttribChanged(Wheel.LeftHand)) then
    Human:NewReachTarget(Wheel.LeftHand)
  elseif Event:Is(AttribChanged(Wheel.RightHand)) then
    Human:NewReachTarget(Wheel.RightHand)
  end
until Event:Is(AnimFinished(Wheel.Turn))
Wheel.Turned = true
claim:Release()
Human:WalkTo(home)
WaitUntilEvent(WalkReached(Human), 10)
