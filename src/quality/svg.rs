//! The report's histograms as one SVG (three panels, as the paper's
//! Figures 18-21 (f)-(h)): tet radius ratio, hex and prism minimum scaled
//! Jacobian (raw values, positive half).

use super::QualityReport;
use std::fmt::Write;

/// One bar chart: labels under the bars, counts as heights.
struct Panel {
    title: String,
    axis: String,
    labels: Vec<String>,
    counts: Vec<usize>,
}

fn panel(out: &mut String, p: &Panel, x0: f64) {
    let (w, h) = (300.0, 200.0);
    let (left, top) = (x0 + 50.0, 40.0);
    let peak = p.counts.iter().copied().max().unwrap_or(0).max(1) as f64;
    let n = p.counts.len().max(1) as f64;
    let bw = w / n;
    let _ = writeln!(out, r#"<text x="{:.1}" y="22" font-size="14" text-anchor="middle">{}</text>"#, left + w / 2.0, p.title);
    let _ = writeln!(out, r#"<line x1="{left}" y1="{top}" x2="{left}" y2="{:.1}" stroke="black"/>"#, top + h);
    let _ = writeln!(out, r#"<line x1="{left}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="black"/>"#, top + h, left + w, top + h);
    for (i, (&c, label)) in p.counts.iter().zip(&p.labels).enumerate() {
        let bh = h * c as f64 / peak;
        let x = left + i as f64 * bw;
        let _ = writeln!(
            out,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{bh:.1}" fill="#4a7ab5" stroke="white"><title>{label}: {c}</title></rect>"##,
            x + 1.0,
            top + h - bh,
            bw - 2.0
        );
        if c > 0 {
            let _ = writeln!(
                out,
                r#"<text x="{:.1}" y="{:.1}" font-size="9" text-anchor="middle">{c}</text>"#,
                x + bw / 2.0,
                top + h - bh - 3.0
            );
        }
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-size="9" text-anchor="end" transform="rotate(-45 {:.1} {:.1})">{label}</text>"#,
            x + bw / 2.0,
            top + h + 12.0,
            x + bw / 2.0,
            top + h + 12.0
        );
    }
    let _ =
        writeln!(out, r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle">{}</text>"#, left + w / 2.0, top + h + 50.0, p.axis);
    let _ = writeln!(
        out,
        r#"<text x="{:.1}" y="{:.1}" font-size="11" text-anchor="middle" transform="rotate(-90 {:.1} {:.1})">elements</text>"#,
        x0 + 15.0,
        top + h / 2.0,
        x0 + 15.0,
        top + h / 2.0
    );
}

/// The SVG document.
pub fn histograms(r: &QualityReport) -> String {
    let rr = &r.tet_radius_ratio;
    let tet = Panel {
        title: format!("tets: radius ratio ({} tets)", rr.total),
        axis: "circumradius / inradius (3 = regular)".into(),
        labels: rr
            .lower
            .iter()
            .enumerate()
            .map(|(k, lo)| if k + 1 == rr.lower.len() { format!(">= {lo:.1}") } else { format!("{lo:.1}-{:.1}", lo + 0.5) })
            .collect(),
        counts: rr.counts.clone(),
    };
    let sj = |title: String, h: &crate::hexdom::JacobianHistogram| {
        // Positive half, bins of 0.1 (negative values cannot occur in a
        // valid mesh; they would be counted in the first bin).
        let first = h.edges.iter().position(|&e| e > -1e-9).unwrap_or(0);
        let mut counts: Vec<usize> = h.counts[first..].to_vec();
        counts[0] += h.counts[..first].iter().sum::<usize>();
        Panel {
            title,
            axis: "minimum scaled Jacobian (raw)".into(),
            labels: h.edges[first..].iter().map(|e| format!("{:.1}-{:.1}", e, e + 0.1)).collect(),
            counts,
        }
    };
    let hex = sj(format!("hexes: min scaled Jacobian ({})", r.hex_scaled_jacobian.count), &r.hex_scaled_jacobian);
    let prism = sj(format!("prisms: min scaled Jacobian ({})", r.prism_scaled_jacobian.count), &r.prism_scaled_jacobian);
    let mut out = String::new();
    let _ = writeln!(out, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(out, r#"<svg xmlns="http://www.w3.org/2000/svg" width="1110" height="320" font-family="sans-serif">"#);
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for (i, p) in [tet, hex, prism].iter().enumerate() {
        panel(&mut out, p, 10.0 + 370.0 * i as f64);
    }
    let _ = writeln!(out, "</svg>");
    out
}
