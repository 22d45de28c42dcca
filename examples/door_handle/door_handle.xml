<?xml version="1.0" encoding="UTF-8"?>
<smartObject xmlns="urn:handhold:smartobject:1" name="DoorHandle">
  <description>A lever door handle on a door in the x-y plane (front +Z), 1 m above the floor. Grasp the lever, not the neck; pressing turns the lever down.</description>
  <geometry mesh="door_handle.obj" unit="m" up="+Y">
    <node name="lever" position="0.0 0.0 0.0" rotation="0.0 0.0 0.0 1.0" faces="3141:6844"/>
  </geometry>
  <features nVertices="3424" nFaces="6844" diagonal="0.193582437305144" radii="0.00580747311915432 0.007743297492205759 0.0096791218652572 0.01258285842483436 0.015486594984411519 0.0193582437305144 0.02322989247661728">
    <tube id="0" kind="protrusion" scaleRadius="0.02322989247661728" convexity="0.8620827824323307">
      <end stop="cap" touches="cap" touchesId="-1"/>
      <end stop="tube" touches="tube" touchesId="1"/>
      <section index="0" centre="0.12396012549281923 4.64273857431414e-12 0.06000000007048538" radius="0.0101196966703832" perimeter="0.06405125189420095" axis="-1.0 -7.867177943515915e-10 -1.1943835362775393e-08"/>
      <section index="1" centre="0.10305065343788784 -1.1807115161797724e-11 0.05999999982074609" radius="0.010910664530531524" perimeter="0.06884451615919882" axis="-0.9999999999978331 2.99164706824404e-07 2.060145911174852e-06"/>
      <section index="2" centre="0.08254260200763235 1.2395304009439968e-08 0.06000008539662704" radius="0.01090214170727833" perimeter="0.06885243204860907" axis="-0.9999985864078053 -0.0002776138333008087 -0.0016583464507893837"/>
      <section index="3" centre="0.06203007514724397 -1.1387907888437756e-05 0.059931973394166844" radius="0.010908603216973393" perimeter="0.07132226476524861" axis="-0.9999999999999934 -8.821524948143867e-08 -7.422132013818438e-08" medial="true"/>
      <section index="4" centre="0.041517805200564084 8.776291324179089e-09 0.06000008235171246" radius="0.010902495245640883" perimeter="0.06885199418263233" axis="-0.999998586557542 0.00027759912456611617 0.0016582586180408383"/>
      <section index="5" centre="0.021007310356136625 -8.199003732659929e-12 0.05999999984356903" radius="0.010906154479973309" perimeter="0.06884859799221268" axis="-0.9844076665563539 0.0007282724223462796 -0.17590058454807153"/>
      <section index="6" centre="0.0021168684210526316 2.915789473684246e-05 0.05295965789473682" radius="0.010825354104356774" perimeter="0.09062805087850093" axis="-0.937036885539661 0.00144634152285922 -0.3492274090536586"/>
    </tube>
    <tube id="1" kind="protrusion" scaleRadius="0.02322989247661728" convexity="0.8620827824323307">
      <end stop="tube" touches="tube" touchesId="0"/>
      <end stop="body" touches="body" touchesId="0"/>
      <section index="0" centre="0.0021168684210526316 2.915789473684246e-05 0.05295965789473682" radius="0.010825354104356774" perimeter="0.09062805087850093" axis="-0.11265207590600984 -0.0015470202114047427 -0.993633290768044"/>
      <section index="1" centre="-4.486747311959876e-06 2.5903207755550557e-08 0.034248514758869794" radius="0.008915322625141713" perimeter="0.05640138795018094" axis="-0.05262294538431526 -0.0007254367107915801 -0.9986141894448818"/>
      <section index="2" centre="1.4260887253577022e-07 -2.235352978629494e-08 0.012791012529680526" radius="0.008899151715398705" perimeter="0.056190873749801015" axis="8.471474651885998e-05 1.0367005240761114e-05 -0.9999999963579684"/>
      <section index="3" centre="-2.6019700168766883e-06 2.5655367769994097e-07 0.012000000000000004" radius="0.012456746778752832" perimeter="0.07817870877599452" axis="-0.003469682331441564 0.00035259303846567954 -0.9999939184728415"/>
    </tube>
  </features>
  <graspRegions>
    <graspRegion name="Lever" tube="0" sections="1:5" node="lever" activities="open">
      <graspParams name="press" hands="right" thumb="closed" maxPostures="64" seed="0">
        <wristPosition min="0.3" max="0.7"/>
        <wristRoll unit="rad" min="2.007128639793479" max="2.705260340591211"/>
        <wristTilt unit="rad" value="0.0"/>
        <spread unit="rad" value="0.08726646259971647"/>
        <touchTolerance unit="m" value="0.002"/>
      </graspParams>
    </graspRegion>
  </graspRegions>
  <positions>
    <position name="Front" position="0.05 -1.0 0.5" facing="0.0 0.0 -1.0"/>
  </positions>
  <handTargets>
    <handTarget name="RightHand" hand="right" position="0.087275 0.067424 0.080309" rotation="-0.5638890862156283 0.7315536322189425 0.3028721947130948 0.2347910034559439" node="lever" region="Lever" params="press"/>
  </handTargets>
  <animations>
    <animation name="Press" node="lever" duration="1.6">
      <keyframes>
        <key time="0.0" position="0.0 0.0 0.0" rotation="0.0 0.0 0.0 1.0"/>
        <key time="0.4" position="0.0 0.0 0.0" rotation="-0.0 -0.0 -0.3007057995042731 0.9537169507482269"/>
        <key time="1.2" position="0.0 0.0 0.0" rotation="-0.0 -0.0 -0.3007057995042731 0.9537169507482269"/>
        <key time="1.6" position="0.0 0.0 0.0" rotation="0.0 0.0 0.0 1.0"/>
      </keyframes>
    </animation>
  </animations>
  <properties>
    <material>brass</material>
    <property name="Unlatched" type="boolean">false</property>
  </properties>
  <slots>
    <slot name="opener" positions="Front" handTargets="RightHand" activities="open"/>
  </slots>
  <behaviours>
    <behaviour name="OpenDoor" activity="open"><![CDATA[
local claim = Human:Claim(DoorHandle.opener)
Human:WalkTo(DoorHandle.Front)
WaitUntilEvent(WalkReached(Human))
Human:Reach(DoorHandle.RightHand)
WaitUntilEvent(ReachReached(Human))
DoorHandle:StartAnim(DoorHandle.Press)
repeat
  Event = WaitAndReceiveEvent()
  if Event:Is(AttribChanged(DoorHandle.RightHand)) then
    Human:NewReachTarget(DoorHandle.RightHand)
  end
until Event:Is(AnimFinished(DoorHandle.Press))
DoorHandle.Unlatched = true
claim:Release()
]]></behaviour>
  </behaviours>
</smartObject>
