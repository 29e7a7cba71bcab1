//! highway-env's vehicle physics on the single straight lane, in the package's exact order of
//! floating-point operations (research note §2, §3, §5).
//!
//! On the lane the heading is always exactly 0 (steering is exactly 0 on the lane centre and
//! crashed cars get steering 0), so `cos ψ = 1`, `sin ψ = 0` and every product with them is
//! exact: `x += v·dt` is bit-identical to highway-env's `position += speed·[cos, sin]·dt`.

/// `Vehicle.LENGTH`, `Vehicle.WIDTH`.
pub const LENGTH: f64 = 5.0;
pub const WIDTH: f64 = 2.0;
/// `Vehicle.MAX_SPEED`, `Vehicle.MIN_SPEED` (note: -40, not 0).
pub const MAX_SPEED: f64 = 40.0;
pub const MIN_SPEED: f64 = -40.0;
/// IDM constants (`IDMVehicle`).
pub const IDM_ACC_MAX: f64 = 6.0;
pub const IDM_COMFORT_ACC_MAX: f64 = 3.0;
pub const IDM_COMFORT_ACC_MIN: f64 = -5.0;
pub const IDM_DISTANCE_WANTED: f64 = 5.0 + LENGTH;
pub const IDM_TIME_WANTED: f64 = 1.5;
/// `StraightLane` speed limit of `straight_road_network`.
pub const SPEED_LIMIT: f64 = 30.0;
/// Lane length and the margins of `on_lane` (`VEHICLE_LENGTH = 5`, lane width 4).
pub const LANE_LENGTH: f64 = 10_000.0;
pub const LANE_HALF_WIDTH: f64 = 2.0;

/// `ControlledVehicle.KP_A = 1 / TAU_ACC`, evaluated like Python does.
#[inline]
pub fn kp_a() -> f64 {
    1.0 / 0.6
}

/// What drives a car.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Driver {
    /// The controlled vehicle: its acceleration comes from the action type.
    Ego,
    /// highway-env's `IDMVehicle` (MOBIL is inert on one lane).
    Idm,
    /// The artifact's `BrakingVehicle` ([`crate::config::OtherVehicles::Braking`]).
    Braking,
}

/// One vehicle. Positions are car centres.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Car {
    pub x: f64,
    pub y: f64,
    pub v: f64,
    /// The stored `action["acceleration"]`; `clip_actions` rewrites it in place.
    pub acc: f64,
    pub crashed: bool,
    /// A pending collision displacement, applied (and `crashed` set) in the next `step`.
    pub impact: Option<[f64; 2]>,
    pub check_collisions: bool,
    pub driver: Driver,
    /// Emergency braking (worst-case traffic): constant deceleration, speed never below 0.
    pub braking: bool,
    /// IDM / MDPVehicle target speed.
    pub target_speed: f64,
    /// IDM acceleration exponent, randomised to U(3.5, 4.5).
    pub delta: f64,
    /// `Vehicle.MIN_SPEED` of this car: highway-env's -40, or 0 where the ABZ'25 artifact's
    /// evaluation patches it (a soft floor: like highway-env's clip, the speed may still dip
    /// below it by up to `a*dt` within a sub-step).
    pub min_speed: f64,
}

impl Car {
    pub fn new(x: f64, v: f64, driver: Driver) -> Self {
        Car {
            x,
            y: 0.0,
            v,
            acc: 0.0,
            crashed: false,
            impact: None,
            check_collisions: true,
            driver,
            braking: false,
            target_speed: v,
            delta: 4.0,
            min_speed: MIN_SPEED,
        }
    }
}

/// `utils.not_zero` with eps 0.01.
#[inline]
pub fn not_zero(x: f64) -> f64 {
    const EPS: f64 = 1e-2;
    if x.abs() > EPS {
        x
    } else if x >= 0.0 {
        EPS
    } else {
        -EPS
    }
}

/// Python's `max(a, b)`: the first argument unless the second is strictly larger.
#[inline]
pub fn py_max(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
    }
}

/// Python's `min(a, b)`: the first argument unless the second is strictly smaller.
#[inline]
pub fn py_min(a: f64, b: f64) -> f64 {
    if b < a {
        b
    } else {
        a
    }
}

/// `np.clip(x, lo, hi)` for a scalar.
#[inline]
pub fn np_clip(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

/// `Road.neighbour_vehicles(me)[0]` on the single lane: the car with the smallest
/// `s_v >= s_me` (ties: the later one in the list), among cars on the lane with margin 1.
#[inline]
pub fn front_of(cars: &[Car], me: usize) -> Option<usize> {
    let s = cars[me].x;
    let mut best: Option<(usize, f64)> = None;
    for (k, c) in cars.iter().enumerate() {
        if k == me {
            continue;
        }
        // `on_lane(margin=1)`: |lateral| <= 2 + 1 and -5 <= s < 10000 + 5.
        if !(c.y.abs() <= LANE_HALF_WIDTH + 1.0 && -LENGTH <= c.x && c.x < LANE_LENGTH + LENGTH) {
            continue;
        }
        if s <= c.x && best.is_none_or(|(_, sb)| c.x <= sb) {
            best = Some((k, c.x));
        }
    }
    best.map(|(k, _)| k)
}

/// True when every car is on the lane centre (y = 0, inside the lane's length) and the
/// cars are strictly increasing in x in list order, the usual single-lane state. Then the
/// front vehicle of car k is exactly car k + 1 (no ties, nobody off the lane), and the
/// collision quick reject is monotone in j for a fixed i.
#[inline]
pub fn lane_sorted(cars: &[Car]) -> bool {
    cars.iter()
        .all(|c| c.y == 0.0 && -LENGTH <= c.x && c.x < LANE_LENGTH + LENGTH)
        && cars.windows(2).all(|w| w[0].x < w[1].x)
}

/// `IDMVehicle.acceleration` followed by the ±ACC_MAX clip of `IDMVehicle.act`.
#[inline]
pub fn idm_acceleration(me: &Car, front: Option<&Car>) -> f64 {
    let v0 = np_clip(me.target_speed, 0.0, SPEED_LIMIT);
    let ratio = py_max(me.v, 0.0) / not_zero(v0).abs();
    // `np.power` resolves to the platform `pow` (see the crate docs on AVX-512 numpy builds).
    let mut a = IDM_COMFORT_ACC_MAX * (1.0 - ratio.powf(me.delta));
    if let Some(f) = front {
        let d = f.x - me.x;
        let dv = me.v - f.v;
        let ab = -IDM_COMFORT_ACC_MAX * IDM_COMFORT_ACC_MIN;
        let d_star = IDM_DISTANCE_WANTED + me.v * IDM_TIME_WANTED + me.v * dv / (2.0 * ab.sqrt());
        let q = d_star / not_zero(d);
        a -= IDM_COMFORT_ACC_MAX * (q * q);
    }
    np_clip(a, -IDM_ACC_MAX, IDM_ACC_MAX)
}

/// `Vehicle.step(dt)` on the straight lane: clip_actions (in place), Euler position update
/// with the old speed, pending impact, speed update. `braking` cars additionally never drop
/// below 0 m/s (the worst-case front car; highway-env has no such car).
#[inline]
pub fn vehicle_step(c: &mut Car, dt: f64) {
    if c.crashed {
        // `-1.0 * speed`: negation is exact, so this is the same double (zero sign included).
        c.acc = -c.v;
    }
    if c.v > MAX_SPEED {
        c.acc = py_min(c.acc, 1.0 * (MAX_SPEED - c.v));
    } else if c.v < c.min_speed {
        c.acc = py_max(c.acc, 1.0 * (c.min_speed - c.v));
    }
    c.x += c.v * dt;
    if let Some([ix, iy]) = c.impact.take() {
        c.x += ix;
        c.y += iy;
        c.crashed = true;
    }
    let v = c.v + c.acc * dt;
    c.v = if c.braking && v < 0.0 { 0.0 } else { v };
}

/// `interval_distance` of `utils.py`.
#[inline]
fn interval_distance(min_a: f64, max_a: f64, min_b: f64, max_b: f64) -> f64 {
    if min_a < min_b {
        min_b - max_a
    } else {
        min_a - max_b
    }
}

/// One separating axis: the unit normal, both projected intervals, the projection of the
/// relative displacement and of the centre difference.
struct SatAxis {
    normal: [f64; 2],
    a: [f64; 2],
    b: [f64; 2],
    vp: f64,
    cp: f64,
}

impl SatAxis {
    fn new(normal: [f64; 2], a: [f64; 2], b: [f64; 2], vp: f64, cp: f64) -> Self {
        SatAxis {
            normal,
            a,
            b,
            vp,
            cp,
        }
    }
}

/// Result of `_is_colliding`: (intersecting, will_intersect, translation).
pub type CollisionTest = (bool, bool, Option<[f64; 2]>);

/// `(diagonal_self + diagonal_other) / 2` of the quick reject, evaluated like Python does.
#[inline]
fn half_diagonal_sum() -> f64 {
    let diag = (LENGTH * LENGTH + WIDTH * WIDTH).sqrt();
    (diag + diag) / 2.0
}

/// `RoadObject._is_colliding(other, dt)` for two heading-0 rectangles.
///
/// With heading 0 every edge normal of `are_polygons_intersecting` is exactly one of
/// (-1,0), (0,1), (1,0), (0,-1) (one component is exactly 0, so the normalisation is exact),
/// and every projection is an exact (negated) corner coordinate. Polygon B has the same four
/// normals in the same order, so its pass repeats A's computations and changes nothing; it
/// is skipped.
pub fn is_colliding(a: &Car, b: &Car, dt: f64) -> CollisionTest {
    let dx = b.x - a.x;
    let dy = b.y - a.y;
    // `np.linalg.norm` of (dx, 0) is exactly |dx|. With dy != 0 (only after a crash pushed a
    // car sideways) numpy's BLAS dot may fuse the multiply-add; we use the plain formula.
    let dist = if dy == 0.0 {
        dx.abs()
    } else {
        (dx * dx + dy * dy).sqrt()
    };
    if dist > half_diagonal_sum() + a.v * dt {
        return (false, false, None);
    }
    let (hl, hw) = (LENGTH / 2.0, WIDTH / 2.0);
    let (ax_lo, ax_hi, ay_lo, ay_hi) = (a.x - hl, a.x + hl, a.y - hw, a.y + hw);
    let (bx_lo, bx_hi, by_lo, by_hi) = (b.x - hl, b.x + hl, b.y - hw, b.y + hw);
    // Displacement difference `velocity_a*dt - velocity_b*dt` (its y part is exactly 0).
    let ddx = a.v * dt - b.v * dt;
    // Centre difference: numpy's `a[:-1].mean(axis=0)` adds the 4 corners in order.
    let centre = |lo: f64, hi: f64| (((lo + lo) + hi) + hi) / 4.0;
    let cdx = centre(ax_lo, ax_hi) - centre(bx_lo, bx_hi);
    let cdy = centre(ay_lo, ay_hi) - centre(by_lo, by_hi);
    // Edge order of the polygon: (x-2.5, y-1) -> (x-2.5, y+1) -> (x+2.5, y+1) -> (x+2.5, y-1).
    let axes = [
        SatAxis::new([-1.0, 0.0], [-ax_hi, -ax_lo], [-bx_hi, -bx_lo], -ddx, -cdx),
        SatAxis::new([0.0, 1.0], [ay_lo, ay_hi], [by_lo, by_hi], 0.0, cdy),
        SatAxis::new([1.0, 0.0], [ax_lo, ax_hi], [bx_lo, bx_hi], ddx, cdx),
        SatAxis::new([0.0, -1.0], [-ay_hi, -ay_lo], [-by_hi, -by_lo], 0.0, -cdy),
    ];
    let mut intersecting = true;
    let mut will_intersect = true;
    let mut min_distance = f64::INFINITY;
    let mut axis = [0.0, 0.0];
    for SatAxis {
        normal: n,
        a: [mut min_a, mut max_a],
        b: [min_b, max_b],
        vp,
        cp,
    } in axes
    {
        if interval_distance(min_a, max_a, min_b, max_b) > 0.0 {
            intersecting = false;
        }
        if vp < 0.0 {
            min_a += vp;
        } else {
            max_a += vp;
        }
        let distance = interval_distance(min_a, max_a, min_b, max_b);
        if distance > 0.0 {
            will_intersect = false;
        }
        if !intersecting && !will_intersect {
            break;
        }
        if distance.abs() < min_distance {
            min_distance = distance.abs();
            axis = if cp > 0.0 { n } else { [-n[0], -n[1]] };
        }
    }
    let translation = will_intersect.then(|| [min_distance * axis[0], min_distance * axis[1]]);
    (intersecting, will_intersect, translation)
}

/// `Road.step`'s collision loop over all pairs i < j (objects are empty here).
#[inline]
pub fn handle_collisions(cars: &mut [Car], dt: f64) {
    let n = cars.len();
    let sorted = lane_sorted(cars);
    for i in 0..n {
        for j in (i + 1)..n {
            let (a, b) = (&cars[i], &cars[j]);
            // The common case (cars on the lane centre, far apart) rejected inline with the
            // same predicate `is_colliding` starts with. With the cars sorted, b.x - a.x only
            // grows with j (rounding is monotone), so every later j is rejected as well.
            if a.y == b.y && (b.x - a.x).abs() > half_diagonal_sum() + a.v * dt {
                if sorted {
                    break;
                }
                continue;
            }
            if !(a.check_collisions || b.check_collisions) {
                continue;
            }
            let (intersecting, _will, translation) = is_colliding(&cars[i], &cars[j], dt);
            if let Some([tx, ty]) = translation {
                cars[i].impact = Some([tx / 2.0, ty / 2.0]);
                cars[j].impact = Some([-tx / 2.0, -ty / 2.0]);
            }
            if intersecting {
                cars[i].crashed = true;
                cars[j].crashed = true;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(x: f64, v: f64) -> Car {
        Car::new(x, v, Driver::Idm)
    }

    #[test]
    fn closed_form_collision_predicate() {
        // §3.3: will_intersect <=> gap <= (v_r - v_f) dt, intersecting <=> gap <= 0.
        let dt = 1.0 / 15.0;
        for &(gap, vr, vf) in &[
            (3.0, 30.0, 20.0),
            (0.5, 30.0, 20.0),
            (-0.1, 20.0, 20.0),
            (0.25, 25.0, 20.0),
        ] {
            let r = car(100.0, vr);
            let f = car(100.0 + LENGTH + gap, vf);
            let (inter, will, tr) = is_colliding(&r, &f, dt);
            assert_eq!(inter, gap <= 0.0, "gap {gap}");
            assert_eq!(will, gap <= (vr - vf) * dt, "gap {gap}");
            if let Some([tx, ty]) = tr {
                assert_eq!(ty, 0.0);
                assert!(tx < 0.0, "the rear car is pushed back");
                let expect = (gap - (vr - vf) * dt).abs();
                assert!((tx.abs() - expect).abs() < 1e-12);
            }
        }
    }

    /// The fast paths taken for sorted lanes give exactly the general results.
    #[test]
    fn sorted_lane_fast_paths_agree_with_the_general_search() {
        let mut rng = crate::rng::Pcg64::from_seed(5);
        for _ in 0..2000 {
            let n = 1 + (rng.next_u64() % 7) as usize;
            let mut x = rng.uniform(-4.0, 100.0);
            let mut cars = Vec::new();
            for k in 0..n {
                let mut c = car(x, rng.uniform(-5.0, 45.0));
                c.check_collisions = k == 0 || rng.next_f64() < 0.5;
                cars.push(c);
                // Gaps from overlapping to far apart, including exact ties now and then.
                x += if rng.next_f64() < 0.05 {
                    0.0
                } else {
                    rng.uniform(0.0, 12.0)
                };
            }
            let dt = 1.0 / [5.0, 15.0, 100.0][(rng.next_u64() % 3) as usize];
            if lane_sorted(&cars) {
                for k in 0..n {
                    assert_eq!(front_of(&cars, k), (k + 1 < n).then_some(k + 1));
                }
            }
            let mut fast = cars.clone();
            handle_collisions(&mut fast, dt);
            let mut slow = cars.clone();
            for i in 0..n {
                for j in (i + 1)..n {
                    if !(slow[i].check_collisions || slow[j].check_collisions) {
                        continue;
                    }
                    let (inter, _, tr) = is_colliding(&slow[i], &slow[j], dt);
                    if let Some([tx, ty]) = tr {
                        slow[i].impact = Some([tx / 2.0, ty / 2.0]);
                        slow[j].impact = Some([-tx / 2.0, -ty / 2.0]);
                    }
                    if inter {
                        slow[i].crashed = true;
                        slow[j].crashed = true;
                    }
                }
            }
            assert_eq!(fast, slow);
        }
    }

    #[test]
    fn idm_reverses_behind_a_close_standing_leader() {
        // §5: an IDM car standing 7 m (centre to centre) behind a standing leader reverses.
        let me = Car {
            target_speed: 22.0,
            ..car(0.0, 0.0)
        };
        let leader = car(7.0, 0.0);
        assert!(idm_acceleration(&me, Some(&leader)) < 0.0);
    }

    #[test]
    fn overshoot_clip_persists() {
        let mut c = Car {
            acc: 5.0,
            ..car(0.0, 39.9)
        };
        let dt = 1.0 / 15.0;
        let mut max_v: f64 = 0.0;
        for _ in 0..15 {
            vehicle_step(&mut c, dt);
            max_v = max_v.max(c.v);
        }
        assert!(max_v > 40.2 && max_v < 40.24, "overshoot {max_v}");
        assert!(c.acc < 0.0, "the clipped acceleration stays in the dict");
        assert!(c.v > 40.0 && c.v < 40.02, "final speed {}", c.v);
    }
}
