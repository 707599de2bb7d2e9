//! The output faults: a spoiled checksum and garbage bytes on what the UVC sends.

use rand::Rng;

use super::SimVehicle;

impl SimVehicle {
    /// Applies the output faults active now to formatted lines: a wrong checksum on each, random
    /// bytes (never `$`, so the next sentence still frames) before them.
    pub fn corrupt_output(&mut self, lines: &[String]) -> Vec<u8> {
        let t = self.time();
        let mut out = Vec::new();
        let garbage = self.faults.garbage_bytes(t);
        if garbage > 0 && !lines.is_empty() {
            for _ in 0..garbage {
                let b: u8 = self.rng.random();
                out.push(if b == b'$' { b'#' } else { b });
            }
        }
        let bad = self.faults.bad_checksum(t);
        for line in lines {
            if bad {
                out.extend_from_slice(spoil_checksum(line).as_bytes());
            } else {
                out.extend_from_slice(line.as_bytes());
            }
        }
        out
    }
}

/// The same line with its two checksum digits replaced by a different valid hex value.
fn spoil_checksum(line: &str) -> String {
    let Some(star) = line.rfind('*') else {
        return line.to_string();
    };
    let digits = line.get(star + 1..star + 3).unwrap_or("");
    let good = u8::from_str_radix(digits, 16).unwrap_or(0);
    let rest = line.get(star + 3..).unwrap_or("");
    format!("{}*{:02X}{}", &line[..star], good ^ 0x5A, rest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spoiled_checksum_differs() {
        assert_eq!(spoil_checksum("$ACK,8,0,0*5D\r\n"), "$ACK,8,0,0*07\r\n");
    }
}
