//! Angles in degrees, and the symmetries they come with.

/// Wraps an angle (degrees) into [−period/2, period/2): 360 for directions, 180 for axes
/// that look the same after half a turn.
pub fn wrap_deg(angle_deg: f64, period_deg: f64) -> f64 {
    (angle_deg + period_deg / 2.0).rem_euclid(period_deg) - period_deg / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_into_the_half_open_range() {
        assert_eq!(wrap_deg(190.0, 360.0), -170.0);
        assert_eq!(wrap_deg(180.0, 360.0), -180.0);
        assert_eq!(wrap_deg(-90.0, 180.0), -90.0);
        assert_eq!(wrap_deg(90.0, 180.0), -90.0);
        assert!((wrap_deg(-725.0, 360.0) - -5.0).abs() < 1e-12);
    }
}
