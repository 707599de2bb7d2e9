//! The table and JSON rendering of statistics: one [`TestRow`] per vehicle per test, printed in
//! the paper's Table 2/3 layout or as `{"tests":[...]}`.

use super::engine::{Convention, VehicleStats};

/// One line of Table 2/3: a vehicle in a test (one log).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TestRow {
    pub name: String,
    pub vehicle: String,
    pub samples: u64,
    pub rho_avg: Option<f64>,
    pub sigma_rho: Option<f64>,
    pub beta_avg: Option<f64>,
    pub sigma_beta: Option<f64>,
    pub gamma_avg: Option<f64>,
    pub sigma_gamma: Option<f64>,
}

impl TestRow {
    pub fn new(name: &str, stats: &VehicleStats) -> Self {
        TestRow {
            name: name.to_string(),
            vehicle: stats.name.clone(),
            samples: stats.rho.count,
            rho_avg: stats.rho.mean(),
            sigma_rho: stats.rho.std_population(),
            beta_avg: stats.beta.mean(),
            sigma_beta: stats.beta.std_population(),
            gamma_avg: stats.gamma.mean(),
            sigma_gamma: stats.gamma.std_population(),
        }
    }
}

/// `{"tests":[...]}` exactly as the issue asks (absent values are null).
pub fn rows_to_json(rows: &[TestRow]) -> String {
    #[derive(serde::Serialize)]
    struct Tests<'a> {
        tests: &'a [TestRow],
    }
    // Serializing plain structs of strings and numbers cannot fail; NaN/inf become null.
    serde_json::to_string(&Tests { tests: rows }).unwrap_or_else(|_| String::from("{\"tests\":[]}"))
}

/// What every table says of its numbers, whatever the convention.
const COMMON_HEADER: &str =
    "# sigma = population standard deviation (divides by N) of the values averaged";

/// The table's header lines: how its values are signed, and under `--convention paper` every
/// difference from our default.
pub fn convention_header(convention: Convention) -> String {
    let lines: &[&str] = match convention {
        Convention::Signed => &[
            "# signed values (our convention); gamma = phase difference to the preceding vehicle (Delta gamma_des - e)",
        ],
        Convention::Absolute => &[
            "# absolute values; gamma = |Delta gamma_des - e|, the phase difference to the preceding vehicle",
        ],
        Convention::Paper => &[
            "# the paper's convention (Tables 2 and 3); its differences from ours (replay stats without --convention):",
            "#   rho_avg, sigma_rho: of |rho| (ours: of signed rho = R_des - r, positive inside the circle)",
            "#   beta_avg, sigma_beta: of |beta| (ours: of signed beta, positive pointing inwards)",
            "#   gamma_avg: sign flipped, gamma_(i-1) - gamma_i = e - Delta gamma_des, so -pi/2 on station at a pi/2 offset (ours: Delta gamma_des - e, +pi/2); sigma_gamma is the same",
        ],
    };
    let mut out = String::new();
    for line in lines.iter().copied().chain([COMMON_HEADER]) {
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// The table in the paper's format (Tables 2 and 3); gamma columns only if some row has gamma.
/// `convention` is the one the rows were computed in: the header says it.
pub fn rows_to_table(rows: &[TestRow], convention: Convention) -> String {
    let with_gamma = rows.iter().any(|r| r.gamma_avg.is_some());
    let mut header = vec![
        "Test".to_string(),
        "vehicle".into(),
        "samples".into(),
        "rho_avg (m)".into(),
        "sigma_rho (m)".into(),
        "beta_avg (rad)".into(),
        "sigma_beta (rad)".into(),
    ];
    if with_gamma {
        header.push("gamma_avg (rad)".into());
        header.push("sigma_gamma (rad)".into());
    }
    let cell = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.4}"));
    let mut lines: Vec<Vec<String>> = vec![header];
    for r in rows {
        let mut line = vec![
            r.name.clone(),
            r.vehicle.clone(),
            r.samples.to_string(),
            cell(r.rho_avg),
            cell(r.sigma_rho),
            cell(r.beta_avg),
            cell(r.sigma_beta),
        ];
        if with_gamma {
            line.push(cell(r.gamma_avg));
            line.push(cell(r.sigma_gamma));
        }
        lines.push(line);
    }
    let widths: Vec<usize> = (0..lines[0].len())
        .map(|c| {
            lines
                .iter()
                .map(|l| l[c].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = convention_header(convention);
    for line in lines {
        let padded: Vec<String> = line
            .iter()
            .zip(&widths)
            .map(|(c, w)| format!("{c:<w$}"))
            .collect();
        out.push_str(padded.join("  ").trim_end());
        out.push('\n');
    }
    out
}
