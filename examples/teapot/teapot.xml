<?xml version="1.0" encoding="UTF-8"?>
<smartObject xmlns="urn:handhold:smartobject:1" name="Teapot">
  <description>A teapot on a table (its base at the origin, the floor 0.75 m below). Hot tea: grasp it by the handle, never by the spout.</description>
  <geometry mesh="teapot.obj" unit="m" up="+Y">
    <node name="pot" position="0.0 0.075 0.0" rotation="0.0 0.0 0.0 1.0" faces="0:12108"/>
  </geometry>
  <features nVertices="6054" nFaces="12108" diagonal="0.34069830361186126" radii="0.010220949108355838 0.01362793214447445 0.017034915180593063 0.02214538973477098 0.0272558642889489 0.034069830361186125 0.04088379643342335">
    <tube id="0" kind="handle" scaleRadius="0.017034915180593063" convexity="0.8275348036537817">
      <end stop="body" touches="body" touchesId="0"/>
      <end stop="body" touches="body" touchesId="0"/>
      <section index="0" centre="-0.07799922056575732 0.11107733479191113 4.074461414947278e-06" radius="0.008523085565135494" perimeter="0.05919179468913644" axis="-0.9919196816425524 -0.12686661339422844 -0.000455605110541077"/>
      <section index="1" centre="-0.08345215500189108 0.1103799040041406 1.5698384676195342e-06" radius="0.00789712334454487" perimeter="0.050262025611041455" axis="-0.9083932053573699 -0.4181168611446314 -0.0002736551190349264"/>
      <section index="2" centre="-0.09140947911215642 0.10490483682793474 3.459643449505322e-08" radius="0.007918990918304149" perimeter="0.050041660443525995" axis="-0.7015355373294201 -0.7126344692281881 -5.5962310711295774e-05"/>
      <section index="3" centre="-0.10060799422575882 0.09295264376012502 2.0129709790657482e-07" radius="0.0078995204943333" perimeter="0.05003225927457424" axis="-0.4502861467774218 -0.8928843057444631 5.0750074795448786e-05"/>
      <section index="4" centre="-0.10475510809834143 0.07844143626068797 1.5387325801179972e-06" radius="0.007846326777489789" perimeter="0.05006163621091744" axis="-0.08632765765815838 -0.996266799266407 -1.4238137031469234e-05" medial="true"/>
      <section index="5" centre="-0.10316580054444476 0.0634342068722477 -2.205653486527694e-07" radius="0.00790147691058682" perimeter="0.05002367633880855" axis="0.29009674472071245 -0.9569973228650381 -5.226467076071131e-05"/>
      <section index="6" centre="-0.09615854515752499 0.05008231858729773 -1.0049127887926451e-08" radius="0.007924903143506407" perimeter="0.05004561313908563" axis="0.6238200096218639 -0.781568036135109 2.2074574380825934e-05"/>
      <section index="7" centre="-0.08470525860312923 0.04030546895342141 4.326817417073853e-07" radius="0.00796325264289354" perimeter="0.05029081435139746" axis="0.8414111063046325 -0.540395548296136 3.960976184209119e-05"/>
      <section index="8" centre="-0.07896699410896929 0.03904105993818532 7.992499622085923e-07" radius="0.008333848369149756" perimeter="0.05739627671652816" axis="0.9935911259804175 -0.11303388184625889 -0.00012620511868985406"/>
      <section index="9" centre="-0.07552563914141915 0.03926116813943748 -7.333058898243083e-07" radius="0.009901275116692516" perimeter="0.06909114890410702" axis="0.9979607309994948 0.06382931824582061 -0.000444426853031406"/>
    </tube>
    <tube id="1" kind="protrusion" scaleRadius="0.017034915180593063" convexity="0.9908082127604563">
      <end stop="wide" touches="body" touchesId="0"/>
      <end stop="cap" touches="cap" touchesId="-1"/>
      <section index="0" centre="0.0959674355725336 0.1069620875783098 -1.3941426430900507e-07" radius="0.010403156677988936" perimeter="0.0657778891076408" axis="0.7661568434608562 0.6426536272002168 -8.163640032091815e-05"/>
      <section index="1" centre="0.10630208138194892 0.11563080557245979 -1.240602995667552e-06" radius="0.009402730981846848" perimeter="0.05941329522968138" axis="0.7673244594775102 0.6412583491719881 -0.0009505286758755844"/>
      <section index="2" centre="0.11721723582611923 0.12472069238041335 -2.646275668899216e-05" radius="0.008375908499560993" perimeter="0.054469248661310796" axis="0.7659456407450016 0.6429053342687395 8.11943916522121e-05" medial="true"/>
      <section index="3" centre="0.12900604252606807 0.13468763800561656 1.1661400094877325e-06" radius="0.0072018529650252835" perimeter="0.045524604379098416" axis="0.7636468758843649 0.6456316642149036 0.00178972487928041"/>
    </tube>
  </features>
  <graspRegions>
    <graspRegion name="Handle" tube="0" sections="1:9" node="pot" activities="pour carry">
      <graspParams name="pour" hands="right" thumb="closed" maxPostures="64" seed="0">
        <wristPosition min="0.4" max="0.6"/>
        <wristRoll unit="rad" min="-0.08726646259971649" max="0.6108652381980153"/>
        <wristTilt unit="rad" value="0.0"/>
        <spread unit="rad" value="0.08726646259971647"/>
        <touchTolerance unit="m" value="0.002"/>
      </graspParams>
      <graspParams name="carry" hands="right left" thumb="side" maxPostures="64" seed="0">
        <wristPosition min="0.3" max="0.7"/>
        <wristRoll unit="rad" min="-3.141592653589793" max="3.141592653589793"/>
        <wristTilt unit="rad" value="0.0"/>
        <spread unit="rad" value="0.08726646259971647"/>
        <touchTolerance unit="m" value="0.002"/>
        <fingers>thumb index middle ring</fingers>
      </graspParams>
    </graspRegion>
  </graspRegions>
  <positions>
    <position name="Front" position="0.0 -0.75 -0.45" facing="0.0 0.0 1.0"/>
  </positions>
  <handTargets>
    <handTarget name="RightHand" hand="right" position="-0.193318 0.085596 0.093557" rotation="0.7922479994807049 0.04186920440485939 -0.6079166224354234 0.03205397335794828" node="pot" region="Handle" params="pour"/>
  </handTargets>
  <animations>
    <animation name="Pour" node="pot" duration="2.0">
      <rotate axis="0.0 0.0 1.0" angle="-0.8726646259971648" unit="rad"/>
    </animation>
  </animations>
  <properties>
    <mass unit="kg">0.9</mass>
    <material>porcelain</material>
    <property name="Contents" type="string">tea</property>
    <property name="temperature" type="float" unit="K">353.15</property>
    <property name="capacity" type="float" unit="m3">0.0012</property>
  </properties>
  <slots>
    <slot name="pourer" positions="Front" handTargets="RightHand" activities="pour"/>
  </slots>
  <behaviours>
    <behaviour name="PourTea" activity="pour"><![CDATA[
local claim = Human:Claim(Teapot.pourer)
Human:WalkTo(Teapot.Front)
WaitUntilEvent(WalkReached(Human))
Human:Grasp(Teapot.Handle)
WaitUntilEvent(GraspClosed(Human))
Teapot:StartAnim(Teapot.Pour)
repeat
  Event = WaitAndReceiveEvent()
until Event:Is(AnimFinished(Teapot.Pour))
Human:Release("right")
Teapot.Contents = "empty"
claim:Release()
]]></behaviour>
  </behaviours>
</smartObject>
