//! The gymnasium-like environment: `reset(seed) -> obs`, `step(action) -> StepResult`.
//!
//! `step` does not allocate: all buffers are sized at `reset`.

use crate::config::{ActionConfig, ConfigError, EnvConfig, OtherVehicles, Physics, SpecConfig};
use crate::physics::{self, np_clip, Car, Driver, LENGTH};
use crate::rng::Pcg64;
use crate::spec::{self, Segment};
use serde::Serialize;

/// The 5x5 Kinematics observation, flattened row-major (presence, x, y, vx, vy per row).
pub type Observation = [f32; 25];

/// `PERCEPTION_DISTANCE = 5 * MAX_SPEED`.
pub const PERCEPTION_DISTANCE: f64 = 5.0 * physics::MAX_SPEED;

/// The reward components of `HighwayEnv._rewards`, in dict order.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RewardComponents {
    pub collision_reward: f64,
    pub right_lane_reward: f64,
    pub high_speed_reward: f64,
    pub on_road_reward: f64,
}

/// `info` of `env.step`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Info {
    pub speed: f64,
    pub crashed: bool,
    pub action: usize,
    pub rewards: RewardComponents,
}

/// What `step` returns: `(obs, reward, terminated, truncated, info)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StepResult {
    pub obs: Observation,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: Info,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("action {action} out of range: this action space has {n} actions (0..{n})")]
    ActionOutOfRange { action: usize, n: usize },
    #[error("step called before reset")]
    NotReset,
    #[error("observation seed value {index} (row {}, column {}): {message}", index / 5, index % 5)]
    BadObservationSeed { index: usize, message: String },
    /// An observation seed of the wrong length (it is the flattened 5x5 observation).
    #[error("expected 25 values, got {0}")]
    ObservationSeedLength(usize),
    #[error("spec physics needs every initial speed in [0, {v_max}], car {car} has {v}")]
    SpeedOutsideSpec { car: usize, v: f64, v_max: f64 },
}

/// The simulator. One instance holds one episode at a time.
pub struct HighwayEnv {
    cfg: EnvConfig,
    frames: usize,
    n_actions: usize,
    /// `DiscreteAction` accelerations for indices 0, 1, 2.
    accel_table: [f64; 3],
    cars: Vec<Car>,
    rng: Pcg64,
    time: f64,
    steps: u64,
    is_reset: bool,
    /// Scratch for the observation's neighbour sort: (|lane distance|, car index).
    near: Vec<(f64, usize)>,
    /// Scratch for the spec physics: each car's motion over the current sub-step.
    segments: Vec<Segment>,
    last_obs: Observation,
    /// Every frame's car states, when recording ([`HighwayEnv::record_frames`]).
    frame_log: Option<Vec<Frame>>,
}

/// The cars after one simulation frame: time since reset and each car's `(x, v, crashed)` in
/// spawn order (the ego first).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Frame {
    pub t: f64,
    pub cars: Vec<(f64, f64, bool)>,
}

/// `lmap(v, [x0, x1], [y0, y1]) = y0 + (v - x0) * (y1 - y0) / (x1 - x0)`, left to right.
#[inline]
fn lmap(v: f64, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    y0 + (v - x0) * (y1 - y0) / (x1 - x0)
}

/// `DiscreteAction` acceleration for action index `i` of 3 with numpy-2 dtype rules: the
/// float32 grid value goes through `lmap` in float32 (Python floats are weak scalars; the
/// range width `y1 - y0` is a Python-float subtraction), then `float()` widens it.
pub fn discrete_acceleration(i: usize, range: (f64, f64)) -> f64 {
    let u = [-1.0f32, 0.0, 1.0][i];
    let (lo, hi) = range;
    let width = (hi - lo) as f32;
    (lo as f32 + (u - (-1.0f32)) * width / 2.0f32) as f64
}

/// `MDPVehicle.speed_to_index`: numpy's round is half to even.
pub fn speed_to_index(target_speeds: &[f64], v: f64) -> usize {
    let n = target_speeds.len();
    let x = (v - target_speeds[0]) / (target_speeds[n - 1] - target_speeds[0]);
    let idx = np_clip((x * (n - 1) as f64).round_ties_even(), 0.0, (n - 1) as f64);
    idx as usize
}

impl HighwayEnv {
    /// Validates the configuration once; `reset`/`step` cannot fail on it afterwards.
    pub fn new(cfg: EnvConfig) -> Result<Self, EnvError> {
        cfg.validate()?;
        let accel_table = match &cfg.action {
            ActionConfig::Discrete { acceleration_range } => {
                [0, 1, 2].map(|i| discrete_acceleration(i, *acceleration_range))
            }
            ActionConfig::Asymmetric { brake, accelerate } => [*brake, 0.0, *accelerate],
            ActionConfig::Meta { .. } => [0.0; 3],
        };
        let n = cfg.vehicles_count + 1;
        Ok(HighwayEnv {
            frames: cfg.frames(),
            n_actions: cfg.action.n_actions(),
            accel_table,
            cars: Vec::with_capacity(n),
            rng: Pcg64::from_seed(0),
            time: 0.0,
            steps: 0,
            is_reset: false,
            near: Vec::with_capacity(n),
            segments: Vec::with_capacity(n),
            last_obs: [0.0; 25],
            frame_log: None,
            cfg,
        })
    }

    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }
    /// `road.vehicles`: the ego first, then the other cars in spawn order.
    pub fn cars(&self) -> &[Car] {
        &self.cars
    }
    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }
    pub fn last_observation(&self) -> &Observation {
        &self.last_obs
    }

    /// Starts (or stops) recording every frame's car states, for trajectory figures; reading
    /// them never changes the dynamics. The log starts empty at each call.
    pub fn record_frames(&mut self, on: bool) {
        self.frame_log = on.then(Vec::new);
    }

    /// The frames recorded since [`Self::record_frames`] (empty when not recording).
    pub fn take_frames(&mut self) -> Vec<Frame> {
        self.frame_log
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    fn log_frame(&mut self) {
        if let Some(log) = &mut self.frame_log {
            log.push(Frame {
                t: self.steps as f64 / self.cfg.simulation_frequency as f64,
                cars: self.cars.iter().map(|c| (c.x, c.v, c.crashed)).collect(),
            });
        }
    }

    /// `env.reset(seed=seed)`: the scene of `HighwayEnv._create_vehicles`, draw for draw.
    pub fn reset(&mut self, seed: u64) -> Observation {
        self.rng = Pcg64::from_seed(seed);
        self.spawn_scene()
    }

    /// `env.reset()` without a seed: the scene is drawn from where the random stream of the
    /// previous episode left off, as gymnasium's `np_random` continues (before any seeded
    /// reset, the stream of seed 0).
    pub fn reset_continue(&mut self) -> Observation {
        self.spawn_scene()
    }

    fn spawn_scene(&mut self) -> Observation {
        self.cars.clear();
        // `np.exp(-5/40 * lanes)`; numpy computes it with libm except in its AVX-512 builds.
        let lanes = self.cfg.lanes_count as f64;
        let exp_factor = (-5.0 / 40.0 * lanes).exp();
        // Ego: `Vehicle.create_random(road, speed=25, spacing=ego_spacing)` on an empty road.
        let speed = 25.0;
        let offset = self.cfg.ego_spacing * (12.0 + 1.0 * speed) * exp_factor;
        let mut x0 = 3.0 * offset;
        x0 += offset * self.rng.uniform(0.9, 1.1);
        self.cars.push(Car::new(x0, speed, Driver::Ego));
        let spacing = 1.0 / self.cfg.vehicles_density;
        // `np.max` of all longitudinal positions so far, kept as a running maximum.
        let mut x_max = x0;
        for _ in 0..self.cfg.vehicles_count {
            let v = self
                .rng
                .uniform(0.7 * physics::SPEED_LIMIT, 0.8 * physics::SPEED_LIMIT);
            let offset = spacing * (12.0 + 1.0 * v) * exp_factor;
            let mut x0 = x_max;
            x0 += offset * self.rng.uniform(0.9, 1.1);
            x_max = x_max.max(x0);
            let car = self.other_car(x0, v);
            self.cars.push(car);
        }
        self.finish_reset()
    }

    /// Scene seeding from a 25-value normalised observation (the LS-Lab artifact's
    /// `observation_seed`): ego at (200·x, 80·v), present cars at 200·(x + x_ego),
    /// 80·(v + v_ego), as the NCubeV de-normalisation reads the NN inputs. Rows are spawn
    /// order. Each present car draws its IDM `DELTA` from the seeded stream in row order.
    pub fn reset_from_observation(
        &mut self,
        seed: u64,
        obs: &[f64; 25],
    ) -> Result<Observation, EnvError> {
        validate_observation_seed(obs)?;
        self.rng = Pcg64::from_seed(seed);
        self.cars.clear();
        let (xf_net, vf_net) = (obs[1], obs[3]);
        self.cars
            .push(Car::new(200.0 * xf_net, 80.0 * vf_net, Driver::Ego));
        for row in 1..5 {
            let r = &obs[row * 5..row * 5 + 5];
            if r[0] == 0.0 {
                continue;
            }
            let car = self.other_car(200.0 * (r[1] + xf_net), 80.0 * (r[3] + vf_net));
            self.cars.push(car);
        }
        if let Physics::Spec(s) = &self.cfg.physics {
            for (k, c) in self.cars.iter().enumerate() {
                if !(0.0..=s.v_max).contains(&c.v) {
                    return Err(EnvError::SpeedOutsideSpec {
                        car: k,
                        v: c.v,
                        v_max: s.v_max,
                    });
                }
            }
        }
        Ok(self.finish_reset())
    }

    /// A non-ego car of the configured type, after its `randomize_behavior()`: an IDM car draws
    /// its exponent `DELTA` from the scene's stream; a braking car draws nothing.
    fn other_car(&mut self, x: f64, v: f64) -> Car {
        let mut car = match self.cfg.traffic.others {
            OtherVehicles::Idm => {
                let mut car = Car::new(x, v, Driver::Idm);
                car.delta = self.rng.uniform(3.5, 4.5);
                car
            }
            OtherVehicles::Braking => Car::new(x, v, Driver::Braking),
        };
        car.check_collisions = self.cfg.others_check_collisions;
        car
    }

    fn finish_reset(&mut self) -> Observation {
        if let ActionConfig::Meta { target_speeds, .. } = &self.cfg.action {
            // MDPVehicle: target = speed, then snapped to the grid via speed_to_index.
            let ego = &mut self.cars[0];
            ego.target_speed = target_speeds[speed_to_index(target_speeds, ego.target_speed)];
        }
        for c in &mut self.cars {
            c.min_speed = match c.driver {
                Driver::Braking => self.cfg.traffic.braking_min_speed,
                Driver::Ego | Driver::Idm => self.cfg.min_speed,
            };
        }
        if self.cfg.traffic.front_brake && self.cars.len() > 1 {
            self.cars[1].braking = true;
        }
        let n = self.cars.len();
        self.near.clear();
        self.near.reserve(n);
        self.segments.clear();
        self.segments.reserve(n);
        self.time = 0.0;
        self.steps = 0;
        self.is_reset = true;
        self.last_obs = self.observe();
        self.last_obs
    }

    /// `env.step(action)`. Stepping after termination continues the dynamics, like highway-env.
    pub fn step(&mut self, action: usize) -> Result<StepResult, EnvError> {
        if !self.is_reset {
            return Err(EnvError::NotReset);
        }
        if action >= self.n_actions {
            return Err(EnvError::ActionOutOfRange {
                action,
                n: self.n_actions,
            });
        }
        self.time += 1.0 / self.cfg.policy_frequency as f64;
        self.traffic_round();
        match &self.cfg.physics {
            Physics::HighwayEnv => self.simulate_highway_env(action),
            Physics::Spec(s) => {
                let s = s.clone();
                self.simulate_spec(action, &s)
            }
        }
        let obs = self.observe();
        self.last_obs = obs;
        let (reward, rewards) = self.reward();
        let ego = &self.cars[0];
        Ok(StepResult {
            obs,
            reward,
            terminated: ego.crashed,
            truncated: self.time >= self.cfg.duration,
            info: Info {
                speed: ego.v,
                crashed: ego.crashed,
                action,
                rewards,
            },
        })
    }

    /// Worst-case traffic: each control round, every other car that is not yet braking
    /// starts an emergency brake with the configured probability (one draw per such car,
    /// continuing the scene's random stream).
    fn traffic_round(&mut self) {
        let p = self.cfg.traffic.brake_probability;
        if p <= 0.0 {
            return;
        }
        for c in self.cars.iter_mut().skip(1) {
            if !c.braking && !c.crashed && self.rng.next_f64() < p {
                c.braking = true;
            }
        }
    }

    fn apply_ego_action(&mut self, action: usize) {
        match &self.cfg.action {
            ActionConfig::Discrete { .. } | ActionConfig::Asymmetric { .. } => {
                self.cars[0].acc = self.accel_table[action]
            }
            ActionConfig::Meta {
                target_speeds,
                lateral,
            } => {
                // 5 actions: LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER (lane changes clip
                // back to lane 0 on one lane, i.e. act as IDLE); 3: SLOWER, IDLE, FASTER.
                let delta: isize = match (*lateral, action) {
                    (true, 3) | (false, 2) => 1,
                    (true, 4) | (false, 0) => -1,
                    _ => 0,
                };
                if delta != 0 {
                    let ego = &mut self.cars[0];
                    let n = target_speeds.len() as isize;
                    let idx =
                        (speed_to_index(target_speeds, ego.v) as isize + delta).clamp(0, n - 1);
                    ego.target_speed = target_speeds[idx as usize];
                }
            }
        }
    }

    /// `AbstractEnv._simulate`: frames sub-steps of act / step / collisions.
    fn simulate_highway_env(&mut self, action: usize) {
        let dt = 1.0 / self.cfg.simulation_frequency as f64;
        let meta = matches!(self.cfg.action, ActionConfig::Meta { .. });
        let brake = -self.cfg.traffic.brake_deceleration;
        for frame in 0..self.frames {
            if frame == 0 {
                self.apply_ego_action(action);
            }
            // road.act(): accelerations from one snapshot (IDM reads positions and speeds
            // only, so writing `acc` in place does not change the snapshot).
            let sorted = physics::lane_sorted(&self.cars);
            let n = self.cars.len();
            for k in 0..n {
                let c = self.cars[k];
                let acc = match c.driver {
                    Driver::Ego if meta => physics::kp_a() * (c.target_speed - c.v),
                    Driver::Ego => continue,
                    Driver::Idm if c.crashed => continue,
                    // `BrakingVehicle.act()` every frame; a crashed one is clipped to
                    // `-speed` in `vehicle_step`, as `clip_actions` does.
                    Driver::Braking => brake,
                    Driver::Idm if c.braking => brake,
                    Driver::Idm => {
                        let front = if sorted {
                            (k + 1 < n).then_some(k + 1)
                        } else {
                            physics::front_of(&self.cars, k)
                        };
                        physics::idm_acceleration(&c, front.map(|f| &self.cars[f]))
                    }
                };
                self.cars[k].acc = acc;
            }
            for c in self.cars.iter_mut() {
                physics::vehicle_step(c, dt);
            }
            physics::handle_collisions(&mut self.cars, dt);
            self.steps += 1;
            self.log_frame();
        }
    }

    /// The ABZ-spec physics for one control cycle.
    fn simulate_spec(&mut self, action: usize, s: &SpecConfig) {
        let period = 1.0 / self.cfg.policy_frequency as f64;
        // Both draws happen every cycle, so the stream does not depend on the actions.
        let cycle = if s.random_cycle {
            period * (1.0 - self.rng.next_f64())
        } else {
            period
        };
        let b = self.rng.uniform(s.b_min, s.b_max);
        let ego_acc = [-b, 0.0, s.a_max][action];
        let h = cycle / self.frames as f64;
        let brake = -self.cfg.traffic.brake_deceleration;
        for _ in 0..self.frames {
            self.segments.clear();
            for k in 0..self.cars.len() {
                let c = &self.cars[k];
                let a = if c.crashed {
                    -s.b_max
                } else {
                    match c.driver {
                        Driver::Ego => ego_acc,
                        Driver::Braking => brake,
                        Driver::Idm if c.braking => brake,
                        Driver::Idm => {
                            let front = physics::front_of(&self.cars, k).map(|f| &self.cars[f]);
                            physics::idm_acceleration(c, front)
                        }
                    }
                };
                let a = a.clamp(-s.b_max, s.a_max);
                self.segments.push(Segment {
                    x: c.x,
                    v: c.v,
                    a,
                    v_max: s.v_max,
                });
            }
            for (c, seg) in self.cars.iter_mut().zip(self.segments.iter()) {
                let (x, v) = spec::integrate(seg, h, s.integrator);
                c.x = x;
                c.v = v;
                c.acc = seg.a;
            }
            let n = self.cars.len();
            for i in 0..n {
                for j in (i + 1)..n {
                    if !(self.cars[i].check_collisions || self.cars[j].check_collisions) {
                        continue;
                    }
                    let (si, sj) = (&self.segments[i], &self.segments[j]);
                    let (rear, front) = if si.x <= sj.x { (si, sj) } else { (sj, si) };
                    if spec::min_gap(rear, front, h, LENGTH, s.integrator) < 0.0 {
                        self.cars[i].crashed = true;
                        self.cars[j].crashed = true;
                    }
                }
            }
            self.steps += 1;
            self.log_frame();
        }
    }

    /// `KinematicObservation.observe` with the default (normalised, clipped, sorted) settings.
    fn observe(&mut self) -> Observation {
        let mut obs = [0.0f32; 25];
        let ego = self.cars[0];
        let write_row = |obs: &mut Observation, row: usize, vals: [f64; 5]| {
            // Feature ranges: x ±200, y ±4·lanes, vx/vy ±80; then clip to [-1, 1].
            let y_hi = 4.0 * self.cfg.lanes_count as f64;
            let ranges = [(-200.0, 200.0), (-y_hi, y_hi), (-80.0, 80.0), (-80.0, 80.0)];
            obs[row * 5] = vals[0] as f32;
            for (k, (lo, hi)) in ranges.into_iter().enumerate() {
                let z = np_clip(lmap(vals[k + 1], lo, hi, -1.0, 1.0), -1.0, 1.0);
                obs[row * 5 + k + 1] = z as f32;
            }
        };
        write_row(&mut obs, 0, [1.0, ego.x, ego.y, ego.v * 1.0, ego.v * 0.0]);
        // `close_objects_to`: Euclidean distance < 200, not more than 10 m behind, then a
        // stable sort by |lane distance| (insertion sort: stable and allocation-free).
        self.near.clear();
        for (k, c) in self.cars.iter().enumerate().skip(1) {
            let dx = c.x - ego.x;
            let dy = c.y - ego.y;
            let dist = if dy == 0.0 {
                dx.abs()
            } else {
                (dx * dx + dy * dy).sqrt()
            };
            if dist < PERCEPTION_DISTANCE && -2.0 * LENGTH < dx {
                let key = dx.abs();
                let mut pos = self.near.len();
                self.near.push((key, k));
                while pos > 0 && self.near[pos - 1].0 > key {
                    self.near.swap(pos - 1, pos);
                    pos -= 1;
                }
            }
        }
        for (row, &(_, k)) in self.near.iter().take(4).enumerate() {
            let c = &self.cars[k];
            write_row(
                &mut obs,
                row + 1,
                [
                    1.0,
                    c.x - ego.x,
                    c.y - ego.y,
                    c.v * 1.0 - ego.v * 1.0,
                    c.v * 0.0 - ego.v * 0.0,
                ],
            );
        }
        obs
    }

    /// `HighwayEnv._reward`.
    fn reward(&self) -> (f64, RewardComponents) {
        let ego = &self.cars[0];
        let r = &self.cfg.reward;
        let on_road = ego.y.abs() <= physics::LANE_HALF_WIDTH
            && -LENGTH <= ego.x
            && ego.x < physics::LANE_LENGTH + LENGTH;
        let forward_speed = ego.v * 1.0;
        let scaled = lmap(
            forward_speed,
            r.reward_speed_range.0,
            r.reward_speed_range.1,
            0.0,
            1.0,
        );
        let comps = RewardComponents {
            collision_reward: if ego.crashed { 1.0 } else { 0.0 },
            // lane id / max(lanes - 1, 1), always 0 on one lane.
            right_lane_reward: 0.0,
            high_speed_reward: np_clip(scaled, 0.0, 1.0),
            on_road_reward: if on_road { 1.0 } else { 0.0 },
        };
        let mut reward = 0.0 + r.collision_reward * comps.collision_reward;
        reward += r.right_lane_reward * comps.right_lane_reward;
        reward += r.high_speed_reward * comps.high_speed_reward;
        // `on_road_reward` has no config weight: `config.get(name, 0)`.
        reward += 0.0 * comps.on_road_reward;
        if r.normalize_reward {
            reward = lmap(
                reward,
                r.collision_reward,
                r.high_speed_reward + r.right_lane_reward,
                0.0,
                1.0,
            );
        }
        reward *= comps.on_road_reward;
        (reward, comps)
    }
}

/// Checks a 25-value observation seed: finite, within [-1, 1], presence 0/1, the ego
/// present, y and vy exactly 0 (one lane), absent rows all zero.
pub fn validate_observation_seed(obs: &[f64; 25]) -> Result<(), EnvError> {
    let bad = |index: usize, message: &str| EnvError::BadObservationSeed {
        index,
        message: message.to_string(),
    };
    for (i, &v) in obs.iter().enumerate() {
        if !v.is_finite() {
            return Err(bad(i, "not a finite number"));
        }
        if !(-1.0..=1.0).contains(&v) {
            return Err(bad(i, "outside the normalised range [-1, 1]"));
        }
    }
    if obs[0] != 1.0 {
        return Err(bad(0, "the ego row must have presence 1"));
    }
    for row in 0..5 {
        let r = &obs[row * 5..row * 5 + 5];
        if r[0] != 0.0 && r[0] != 1.0 {
            return Err(bad(row * 5, "presence must be 0 or 1"));
        }
        if r[2] != 0.0 || r[4] != 0.0 {
            let col = if r[2] != 0.0 { 2 } else { 4 };
            return Err(bad(row * 5 + col, "y and vy must be 0 on the single lane"));
        }
        if r[0] == 0.0 {
            if let Some(k) = (1..5).find(|&k| r[k] != 0.0) {
                return Err(bad(row * 5 + k, "an absent car's row must be all zeros"));
            }
        }
    }
    Ok(())
}
