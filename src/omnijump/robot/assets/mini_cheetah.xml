<!--
  MIT Mini Cheetah for omnijump: the single source of truth for the simulator and the
  trajectory optimiser (which reads every number below through MuJoCo's compiled model).

  Written from the published parameters of MIT's Cheetah-Software (MiniCheetah.h,
  Quadruped.cpp, ActuatorModel.h); see shared/design/mini_cheetah_facts.md.

  Frames and conventions
  - Trunk frame: x forward, y left, z up. Every body frame below is parallel to the trunk
    frame when all joint angles are zero (legs straight down).
  - Joint order FR, FL, HR, HL; per leg abad, hip, knee. qpos = [base position (3),
    base quaternion w x y z (4), 12 joint angles]; qvel = [base linear velocity in the world
    frame (3), base angular velocity in the trunk frame (3), 12 joint rates].
  - Joint signs follow Cheetah-Software, so its poses carry over unchanged: stand
    (0, -0.8, 1.6), fold (0, -1.4, 2.7). Cheetah-Software rotates its hip frames by pi
    about z and turns hip and knee about that frame's +y; we keep the frames unrotated and
    turn about -y instead, which is the same motion. The thigh's published centre of mass
    and inertia are given in that rotated frame, so they are rotated here by Rz(pi):
    (x, y, z) -> (-x, -y, z), which flips the sign of the xz and yz products.
  - Right legs mirror the published left-leg values along y: centre-of-mass y and the xy
    and yz products change sign.

  Rotors: each of the 12 rotors (0.055 kg, diag(33, 33, 63) 1e-6 kg m^2, spin axis last)
  is a jointless body fixed to the link that carries its stator, at the joint it drives:
  abad rotors on the trunk, hip rotors on the abad link, knee rotors on the thigh. The
  rotor's spin relative to that link is modelled by the joint armature, gear^2 * 63e-6
  (0.002268 abad and hip, 0.005484 knee). MuJoCo's armature adds inertia to the joint but
  no angular momentum to the base, so the conserved flight momentum is the links' own
  (what mj_subtreeVel reports and what omnijump.robot.kinematics computes).

  Torques: actuator ctrlrange is the software clamp of the real robot, 17/17/26 N m at the
  joint. The motor model (torque-speed curve) lives in <custom> and is applied by
  omnijump.robot.actuator.

  Self-collision is off (robot geoms have conaffinity 0): the robot collides only with
  terrain. The optimiser guards against leg and body clearance with its own collision points.
-->
<mujoco model="mini_cheetah">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <!-- Elliptic friction cones with impratio 10: MuJoCo's default (pyramidal, impratio 1) lets
       a loaded foot creep; a take-off then lost several cm of push (docs/SIMULATION.md). -->
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81" cone="elliptic" impratio="10"/>

  <custom>
    <numeric name="gear_ratio" data="6 6 9.33"/>
    <numeric name="motor_torque_max_nm" data="3.0"/>
    <numeric name="motor_kt_nm_per_a" data="0.05"/>
    <numeric name="motor_resistance_ohm" data="0.173"/>
    <numeric name="battery_voltage_v" data="24.0"/>
    <numeric name="rotor_spin_inertia_kgm2" data="63e-6"/>
  </custom>

  <default>
    <default class="mini_cheetah">
      <joint damping="0.01" frictionloss="0.2"/>
      <!-- Robot geoms take the terrain's friction: MuJoCo uses the larger of the two, so a
           low value here lets each scene choose in the nominal 0.5 to 0.7 range. -->
      <geom contype="1" conaffinity="0" condim="3" friction="0.5 0.005 0.0001"/>
      <motor ctrllimited="true"/>
      <default class="abad">
        <joint axis="1 0 0" range="-1.5 1.5" armature="0.002268"/>
        <motor ctrlrange="-17 17"/>
      </default>
      <default class="hip">
        <joint axis="0 -1 0" range="-2.6 2.6" armature="0.002268"/>
        <motor ctrlrange="-17 17"/>
      </default>
      <default class="knee">
        <joint axis="0 -1 0" range="-2.7 2.7" armature="0.005484"/>
        <motor ctrlrange="-26 26"/>
      </default>
      <default class="thigh_collision">
        <geom type="capsule" size="0.018" fromto="0 0 0 0 0 -0.209" rgba="0.25 0.25 0.3 1"/>
      </default>
      <default class="shank_collision">
        <!-- Stops short of the foot sphere so that only the foot touches in normal stance. -->
        <geom type="capsule" size="0.010" fromto="0 0 0 0 0 -0.170" rgba="0.6 0.6 0.65 1"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.019" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="motor_visual">
        <geom type="cylinder" size="0.045 0.02" contype="0" conaffinity="0" group="1"
              rgba="0.8 0.2 0.1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="trunk" pos="0 0 0.3005" childclass="mini_cheetah">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="3.3" diaginertia="0.011253 0.036203 0.042673"/>
      <geom name="trunk_box" type="box" size="0.19 0.049 0.05" rgba="0.15 0.15 0.18 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>

      <!-- ============ FR: front right (side sign -1) ============ -->
      <body name="FR_abad_rotor" pos="0.19 -0.049 0">
        <inertial pos="0 0 0" mass="0.055" diaginertia="63e-6 33e-6 33e-6"/>
      </body>
      <body name="FR_abad" pos="0.19 -0.049 0">
        <joint name="FR_abad" class="abad"/>
        <inertial pos="0 -0.036 0" mass="0.54"
                  fullinertia="381e-6 560e-6 444e-6 -58e-6 0.45e-6 -0.95e-6"/>
        <geom class="motor_visual" pos="0 -0.03 0" zaxis="0 1 0"/>
        <body name="FR_hip_rotor" pos="0 -0.062 0">
          <inertial pos="0 0 0" mass="0.055" diaginertia="33e-6 63e-6 33e-6"/>
        </body>
        <body name="FR_thigh" pos="0 -0.062 0">
          <joint name="FR_hip" class="hip"/>
          <!-- Published izz 408e-6 violates the triangle inequality of the principal
               moments by about 1e-4 kg m^2 (MuJoCo refuses it): raised to 510e-6, the
               moment about the thigh's long axis, which matters least for the leg's
               dynamics; products and the two large moments are kept as published. -->
          <inertial pos="0 0.016 -0.02" mass="0.634"
                    fullinertia="1983e-6 2103e-6 510e-6 -245e-6 -13e-6 1.5e-6"/>
          <geom name="FR_thigh" class="thigh_collision"/>
          <body name="FR_knee_rotor" pos="0 0 0">
            <inertial pos="0 0 0" mass="0.055" diaginertia="33e-6 63e-6 33e-6"/>
          </body>
          <body name="FR_shank" pos="0 0 -0.209">
            <joint name="FR_knee" class="knee"/>
            <inertial pos="0 0 -0.061" mass="0.064" diaginertia="245e-6 248e-6 6e-6"/>
            <geom name="FR_shank" class="shank_collision"/>
            <geom name="FR_foot" class="foot" pos="0 -0.004 -0.195"/>
            <site name="FR_foot" pos="0 -0.004 -0.195" size="0.005"/>
          </body>
        </body>
      </body>

      <!-- ============ FL: front left (side sign +1) ============ -->
      <body name="FL_abad_rotor" pos="0.19 0.049 0">
        <inertial pos="0 0 0" mass="0.055" diaginertia="63e-6 33e-6 33e-6"/>
      </body>
      <body name="FL_abad" pos="0.19 0.049 0">
        <joint name="FL_abad" class="abad"/>
        <inertial pos="0 0.036 0" mass="0.54"
                  fullinertia="381e-6 560e-6 444e-6 58e-6 0.45e-6 0.95e-6"/>
        <geom class="motor_visual" pos="0 0.03 0" zaxis="0 1 0"/>
        <body name="FL_hip_rotor" pos="0 0.062 0">
          <inertial pos="0 0 0" mass="0.055" diaginertia="33e-6 63e-6 33e-6"/>
        </body>
        <body name="FL_thigh" pos="0 0.062 0">
          <joint name="FL_hip" class="hip"/>
          <inertial pos="0 -0.016 -0.02" mass="0.634"
                    fullinertia="1983e-6 2103e-6 510e-6 245e-6 -13e-6 -1.5e-6"/>
          <geom name="FL_thigh" class="thigh_collision"/>
          <body name="FL_knee_rotor" pos="0 0 0">
            <inertial pos="0 0 0" mass="0.055" diaginertia="33e-6 63e-6 33e-6"/>
          </body>
          <body name="FL_shank" pos="0 0 -0.209">
            <joint name="FL_knee" class="knee"/>
            <inertial pos="0 0 -0.061" mass="0.064" diaginertia="245e-6 248e-6 6e-6"/>
            <geom name="FL_shank" class="shank_collision"/>
            <geom name="FL_foot" class="foot" pos="0 0.004 -0.195"/>
            <site name="FL_foot" pos="0 0.004 -0.195" size="0.005"/>
          </body>
        </body>
      </body>

      <!-- ============ HR: hind right (side sign -1) ============ -->
      <body name="HR_abad_rotor" pos="-0.19 -0.049 0">
        <inertial pos="0 0 0" mass="0.055" diaginertia="63e-6 33e-6 33e-6"/>
      </body>
      <body name="HR_abad" pos="-0.19 -0.049 0">
        <joint name="HR_abad" class="abad"/>
        <inertial pos="0 -0.036 0" mass="0.54"
                  fullinertia="381e-6 560e-6 444e-6 -58e-6 0.45e-6 -0.95e-6"/>
        <geom class="motor_visual" pos="0 -0.03 0" zaxis="0 1 0"/>
        <body name="HR_hip_rotor" pos="0 -0.062 0">
          <inertial pos="0 0 0" mass="0.055" diaginertia="33e-6 63e-6 33e-6"/>
        </body>
        <body name="HR_thigh" pos="0 -0.062 0">
          <joint name="HR_hip" class="hip"/>
          <inertial pos="0 0.016 -0.02" mass="0.634"
                    fullinertia="1983e-6 2103e-6 510e-6 -245e-6 -13e-6 1.5e-6"/>
          <geom name="HR_thigh" class="thigh_collision"/>
          <body name="HR_knee_rotor" pos="0 0 0">
            <inertial pos="0 0 0" mass="0.055" diaginertia="33e-6 63e-6 33e-6"/>
          </body>
          <body name="HR_shank" pos="0 0 -0.209">
            <joint name="HR_knee" class="knee"/>
            <inertial pos="0 0 -0.061" mass="0.064" diaginertia="245e-6 248e-6 6e-6"/>
            <geom name="HR_shank" class="shank_collision"/>
            <geom name="HR_foot" class="foot" pos="0 -0.004 -0.195"/>
            <site name="HR_foot" pos="0 -0.004 -0.195" size="0.005"/>
          </body>
        </body>
      </body>

      <!-- ============ HL: hind left (side sign +1) ============ -->
      <body name="HL_abad_rotor" pos="-0.19 0.049 0">
        <inertial pos="0 0 0" mass="0.055" diaginertia="63e-6 33e-6 33e-6"/>
      </body>
      <body name="HL_abad" pos="-0.19 0.049 0">
        <joint name="HL_abad" class="abad"/>
        <inertial pos="0 0.036 0" mass="0.54"
                  fullinertia="381e-6 560e-6 444e-6 58e-6 0.45e-6 0.95e-6"/>
        <geom class="motor_visual" pos="0 0.03 0" zaxis="0 1 0"/>
        <body name="HL_hip_rotor" pos="0 0.062 0">
          <inertial pos="0 0 0" mass="0.055" diaginertia="33e-6 63e-6 33e-6"/>
        </body>
        <body name="HL_thigh" pos="0 0.062 0">
          <joint name="HL_hip" class="hip"/>
          <inertial pos="0 -0.016 -0.02" mass="0.634"
                    fullinertia="1983e-6 2103e-6 510e-6 245e-6 -13e-6 -1.5e-6"/>
          <geom name="HL_thigh" class="thigh_collision"/>
          <body name="HL_knee_rotor" pos="0 0 0">
            <inertial pos="0 0 0" mass="0.055" diaginertia="33e-6 63e-6 33e-6"/>
          </body>
          <body name="HL_shank" pos="0 0 -0.209">
            <joint name="HL_knee" class="knee"/>
            <inertial pos="0 0 -0.061" mass="0.064" diaginertia="245e-6 248e-6 6e-6"/>
            <geom name="HL_shank" class="shank_collision"/>
            <geom name="HL_foot" class="foot" pos="0 0.004 -0.195"/>
            <site name="HL_foot" pos="0 0.004 -0.195" size="0.005"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="FR_abad" joint="FR_abad" class="abad"/>
    <motor name="FR_hip" joint="FR_hip" class="hip"/>
    <motor name="FR_knee" joint="FR_knee" class="knee"/>
    <motor name="FL_abad" joint="FL_abad" class="abad"/>
    <motor name="FL_hip" joint="FL_hip" class="hip"/>
    <motor name="FL_knee" joint="FL_knee" class="knee"/>
    <motor name="HR_abad" joint="HR_abad" class="abad"/>
    <motor name="HR_hip" joint="HR_hip" class="hip"/>
    <motor name="HR_knee" joint="HR_knee" class="knee"/>
    <motor name="HL_abad" joint="HL_abad" class="abad"/>
    <motor name="HL_hip" joint="HL_hip" class="hip"/>
    <motor name="HL_knee" joint="HL_knee" class="knee"/>
  </actuator>

  <keyframe>
    <!-- Base heights put the lowest point of the foot spheres on z = 0 (checked by the tests). -->
    <key name="stand" qpos="0 0 0.3005 1 0 0 0
                            0 -0.8 1.6  0 -0.8 1.6  0 -0.8 1.6  0 -0.8 1.6"/>
    <key name="fold" qpos="0 0 0.1067 1 0 0 0
                           0 -1.4 2.7  0 -1.4 2.7  0 -1.4 2.7  0 -1.4 2.7"/>
  </keyframe>
</mujoco>
