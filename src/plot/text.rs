//! Centred text lines of a figure's title area, and a title that wraps instead of being
//! clipped.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Draws `s` centred horizontally in `area`, its top at `y_px`, at `size_px`.
pub(super) fn centre<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &str,
    size_px: u32,
    y_px: i32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (w, _) = area.dim_in_pixel();
    let style = TextStyle::from(("sans-serif", size_px).into_font())
        .pos(Pos::new(HPos::Center, VPos::Top))
        .color(&BLACK);
    area.draw_text(s, &style, (w as i32 / 2, y_px))
}

/// Draws a run's title in the band `y_px .. y_px + size_px`: on one line when it fits the
/// area's width, else at 3/4 of the size, on one line or on two (the same height) broken
/// at a `", "` separator; a second line that still overflows ends in "…".
pub(super) fn title<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &str,
    size_px: u32,
    y_px: i32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let width_px = area.dim_in_pixel().0.saturating_sub(16);
    let fits = |t: &str, size: u32| {
        area.estimate_text_size(t, &TextStyle::from(("sans-serif", size).into_font()))
            .is_ok_and(|(w, _)| w <= width_px)
    };
    if fits(s, size_px) {
        return centre(area, s, size_px, y_px);
    }
    let small = size_px * 3 / 4;
    if fits(s, small) {
        return centre(area, s, small, y_px + ((size_px - small) / 2) as i32);
    }
    let lines = two_lines(s, |t| fits(t, small));
    centre(area, &lines[0], small, y_px - 2)?;
    centre(
        area,
        &lines[1],
        small,
        y_px - 2 + (small + small / 8) as i32,
    )
}

/// `s` as two lines: the first the longest run of `", "`-separated parts that `fits`
/// with its closing comma (at least one part, and one left for the second), the second the rest, shortened with "…" until it `fits`.
fn two_lines(s: &str, fits: impl Fn(&str) -> bool) -> [String; 2] {
    let parts: Vec<&str> = s.split(", ").collect();
    let mut first = 1;
    while first + 1 < parts.len() && fits(&(parts[..=first].join(", ") + ",")) {
        first += 1;
    }
    let mut rest = parts[first..].join(", ");
    if !fits(&rest) {
        let mut chars: Vec<char> = rest.chars().collect();
        while !chars.is_empty() && !fits(&format!("{}…", chars.iter().collect::<String>())) {
            chars.pop();
        }
        rest = format!("{}…", chars.iter().collect::<String>());
    }
    [parts[..first].join(", ") + ",", rest]
}

#[cfg(test)]
mod tests {
    use super::two_lines;

    /// A line "fits" when it has at most `n` characters.
    fn fits(n: usize) -> impl Fn(&str) -> bool {
        move |t: &str| t.chars().count() <= n
    }

    #[test]
    fn a_long_title_breaks_at_a_separator_and_keeps_every_part() {
        let s = "overnight, run 7: λ_t = 0.3162, λ_M = 0.2, λ_x = 0.25, gain = 0.8";
        let [a, b] = two_lines(s, fits(40));
        assert_eq!(a, "overnight, run 7: λ_t = 0.3162,");
        assert_eq!(b, "λ_M = 0.2, λ_x = 0.25, gain = 0.8");
        assert_eq!(format!("{a} {b}"), s);
        // A title that fits whole still leaves its last part for the second line.
        assert_eq!(
            two_lines("a, b, c", fits(40)),
            ["a, b,".to_string(), "c".to_string()]
        );
    }

    #[test]
    fn a_second_line_that_overflows_ends_in_an_ellipsis_within_the_width() {
        let s = "a, bbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbb";
        let [a, b] = two_lines(s, fits(10));
        assert_eq!(a, "a,");
        assert!(b.ends_with('…') && b.chars().count() <= 10, "{b}");
        assert!(s.contains(b.trim_end_matches('…')));
    }
}
