<?xml version="1.0" encoding="UTF-8"?>
<smartObject xmlns="urn:handhold:smartobject:1" name="Mug">
  <description>A coffee mug on a table (its base at the origin, the floor 0.75 m below).</description>
  <geometry mesh="mug.obj" unit="m" up="+Y"/>
  <features nVertices="5819" nFaces="11638" diagonal="0.17268206127447056" radii="0.005180461838234117 0.006907282450978823 0.008634103063723529 0.011224333982840586 0.013814564901957645 0.017268206127447058 0.020721847352936466">
    <tube id="0" kind="handle" scaleRadius="0.013814564901957645" convexity="0.8186953049035567">
      <end stop="body" touches="body" touchesId="0"/>
      <end stop="body" touches="body" touchesId="0"/>
      <section index="0" centre="0.039617831743702384 0.024047480945617896 2.7853543013582265e-08" radius="0.007684891250283165" perimeter="0.0482094835667597" axis="0.9999999995187255 -2.7416335311302087e-05 -1.4522173324143475e-05"/>
      <section index="1" centre="0.04153583274660866 0.024047428361059248 9.112414141085203e-20" radius="0.005956331193624073" perimeter="0.03718149478897265" axis="0.9886781147360418 0.15005194245294703 -2.8431856465732414e-06"/>
      <section index="2" centre="0.04930351246191369 0.0255174793041177 7.907175946558574e-20" radius="0.005982072881145988" perimeter="0.03749271971974185" axis="0.923173625665875 0.38438321617225024 -1.0155165624873956e-17"/>
      <section index="3" centre="0.06007396588492442 0.03176617924326243 -1.1280045864449798e-19" radius="0.005996114187921082" perimeter="0.03754563400862625" axis="0.7426672282621594 0.6696606514238401 -5.1021254924616035e-18"/>
      <section index="4" centre="0.06739476878767472 0.04183030695444219 -4.5215211303696196e-20" radius="0.005995753446097069" perimeter="0.03746672514986381" axis="0.4076584179328712 0.9131344995609728 -4.748672607718299e-18"/>
      <section index="5" centre="0.06999999999999998 0.053999999999999986 -2.2842541383258985e-19" radius="0.005973880107359509" perimeter="0.03708137956466964" axis="1.140356437575074e-15 1.0 7.430789114307316e-18" medial="true"/>
      <section index="6" centre="0.06739476878767475 0.06616969304555781 1.3564563391108862e-19" radius="0.005995753446097074" perimeter="0.0374667251498638" axis="-0.40765841793286994 0.9131344995609735 8.223176320380192e-18"/>
      <section index="7" centre="0.06007396588492444 0.07623382075673758 -2.820011466112451e-20" radius="0.0059961141879210774" perimeter="0.037545634008626226" axis="-0.74266722826216 0.6696606514238391 -9.278112689752269e-18"/>
      <section index="8" centre="0.04930351246191369 0.08248252069588229 -9.036772510352657e-20" radius="0.005982072881145989" perimeter="0.03749271971974185" axis="-0.9231977243828295 0.3843253331415522 1.2746860317691425e-17"/>
      <section index="9" centre="0.04153851673568133 0.0839500905016326 2.2772423934334747e-19" radius="0.005960405583823627" perimeter="0.03719555501411514" axis="-0.9886764737590931 0.15006275432393457 1.2815005633520573e-17"/>
      <section index="10" centre="0.039618883300889876 0.08395246780707778 3.5162294625979854e-20" radius="0.007687629915079528" perimeter="0.048178479605165775" axis="-0.9999992331633454 0.0012384154073843774 -1.0031175409003514e-16"/>
    </tube>
  </features>
  <graspRegions>
    <graspRegion name="Handle" tube="0" sections="1:10" activities="drink carry">
      <graspParams name="drink" hands="right" thumb="closed" maxPostures="64" seed="0">
        <wristPosition min="0.4" max="0.6"/>
        <wristRoll unit="rad" min="-0.3490658503988659" max="0.3490658503988659"/>
        <wristTilt unit="rad" value="-0.5235987755982988"/>
        <spread unit="rad" value="0.08726646259971647"/>
        <touchTolerance unit="m" value="0.002"/>
      </graspParams>
    </graspRegion>
  </graspRegions>
  <positions>
    <position name="Front" position="0.0 -0.75 0.55" facing="0.0 0.0 -1.0"/>
  </positions>
  <handTargets>
    <handTarget name="RightHand" hand="right" position="0.095424 0.09996 0.10713" rotation="-0.11010856618450486 0.6984812871192198 -0.2538838256307763 0.6599568154660973" region="Handle" params="drink"/>
  </handTargets>
  <properties>
    <mass unit="kg">0.35</mass>
    <material>ceramic</material>
    <property name="Contents" type="string">coffee</property>
  </properties>
  <slots>
    <slot name="drinker" positions="Front" handTargets="RightHand" activities="drink"/>
  </slots>
  <behaviours>
    <behaviour name="Drink" activity="drink"><![CDATA[
local claim = Human:Claim(Mug.drinker)
Human:WalkTo(Mug.Front)
WaitUntilEvent(WalkReached(Human))
Human:Grasp(Mug.Handle)
WaitUntilEvent(GraspClosed(Human))
Mug.Contents = "empty"
Human:Release("right")
claim:Release()
]]></behaviour>
  </behaviours>
</smartObject>
