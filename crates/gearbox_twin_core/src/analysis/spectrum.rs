//! Amplitude spectra of sampled signals (Hann window, realfft).

use realfft::RealFftPlanner;

/// A single-sided amplitude spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    /// Bin frequencies [Hz].
    pub frequency_hz: Vec<f64>,
    /// Amplitude of a sinusoid at that bin (window-corrected), in the signal's unit.
    pub amplitude: Vec<f64>,
    /// Bin spacing [Hz].
    pub resolution_hz: f64,
}

impl Spectrum {
    /// Amplitude at the bin nearest to `f` (largest within ±`bins` bins).
    pub fn amplitude_near(&self, f: f64, bins: usize) -> f64 {
        let k = (f / self.resolution_hz).round() as isize;
        let lo = (k - bins as isize).max(0) as usize;
        let hi = ((k + bins as isize) as usize).min(self.amplitude.len().saturating_sub(1));
        if lo > hi {
            return 0.0;
        }
        self.amplitude[lo..=hi].iter().cloned().fold(0.0, f64::max)
    }

    /// Frequency of the strongest bin in `[f_lo, f_hi]`, refined by parabolic interpolation
    /// of the log amplitude.
    pub fn peak_in(&self, f_lo: f64, f_hi: f64) -> Option<(f64, f64)> {
        let lo = (f_lo / self.resolution_hz).ceil().max(1.0) as usize;
        let hi = ((f_hi / self.resolution_hz).floor() as usize).min(self.amplitude.len() - 2);
        if lo > hi {
            return None;
        }
        let k = (lo..=hi).max_by(|&a, &b| self.amplitude[a].total_cmp(&self.amplitude[b]))?;
        let (a, b, c) = (
            self.amplitude[k - 1].max(1e-300).ln(),
            self.amplitude[k].max(1e-300).ln(),
            self.amplitude[k + 1].max(1e-300).ln(),
        );
        let den = a - 2.0 * b + c;
        let d = if den.abs() > 1e-300 {
            0.5 * (a - c) / den
        } else {
            0.0
        };
        Some((
            (k as f64 + d.clamp(-0.5, 0.5)) * self.resolution_hz,
            self.amplitude[k],
        ))
    }
}

/// Hann-windowed amplitude spectrum of `x` (mean removed) sampled at `fs`.
pub fn amplitude_spectrum(x: &[f64], fs: f64) -> Spectrum {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n.max(1) as f64;
    let w: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / n as f64).cos())
        .collect();
    let wsum: f64 = w.iter().sum();
    let mut buf: Vec<f64> = x.iter().zip(&w).map(|(a, b)| (a - mean) * b).collect();
    let mut planner = RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n);
    let mut out = fft.make_output_vec();
    fft.process(&mut buf, &mut out).expect("fft sizes match");
    let amplitude = out.iter().map(|c| 2.0 * c.norm() / wsum).collect();
    let res = fs / n as f64;
    Spectrum {
        frequency_hz: (0..out.len()).map(|k| k as f64 * res).collect(),
        amplitude,
        resolution_hz: res,
    }
}

/// Welch-averaged amplitude spectrum: segments of `segment` samples with 50 % overlap.
pub fn averaged_spectrum(x: &[f64], fs: f64, segment: usize) -> Spectrum {
    let seg = segment.min(x.len()).max(2);
    let mut acc: Option<Spectrum> = None;
    let mut count = 0usize;
    let mut start = 0;
    while start + seg <= x.len() {
        let s = amplitude_spectrum(&x[start..start + seg], fs);
        match acc.as_mut() {
            None => acc = Some(s),
            Some(a) => {
                for (p, q) in a.amplitude.iter_mut().zip(&s.amplitude) {
                    *p += q;
                }
            }
        }
        count += 1;
        start += seg / 2;
    }
    let mut a = acc.unwrap_or_else(|| amplitude_spectrum(x, fs));
    if count > 1 {
        for p in a.amplitude.iter_mut() {
            *p /= count as f64;
        }
    }
    a
}

/// [`averaged_spectrum`] fed sample by sample: the same spectrum, bit for bit, while holding
/// one segment of samples instead of the whole signal (so that a long run's memory does not
/// grow with its duration). The signal's length must be known in advance (it sets the
/// segment as [`averaged_spectrum`] does).
#[derive(Debug, Clone)]
pub struct AveragedSpectrum {
    fs: f64,
    seg: usize,
    /// The last `seg` samples (a ring, oldest at `next` once full).
    ring: Vec<f64>,
    next: usize,
    /// Samples fed so far.
    n: usize,
    acc: Option<Spectrum>,
    count: usize,
    scratch: Vec<f64>,
}

impl AveragedSpectrum {
    /// An average over half-overlapping segments of `segment` samples of a signal of `len`
    /// samples at `fs` (the segment is cut to the signal as in [`averaged_spectrum`]).
    pub fn new(fs: f64, segment: usize, len: usize) -> AveragedSpectrum {
        let seg = segment.min(len).max(2);
        AveragedSpectrum {
            fs,
            seg,
            ring: Vec::with_capacity(seg),
            next: 0,
            n: 0,
            acc: None,
            count: 0,
            scratch: Vec::with_capacity(seg),
        }
    }

    /// Feeds the next sample.
    pub fn push(&mut self, x: f64) {
        if self.ring.len() < self.seg {
            self.ring.push(x);
        } else {
            self.ring[self.next] = x;
            self.next = (self.next + 1) % self.seg;
        }
        self.n += 1;
        // a segment ends at every seg/2 samples once the first is full (starts 0, seg/2, …)
        if self.n >= self.seg && (self.n - self.seg).is_multiple_of(self.seg / 2) {
            self.scratch.clear();
            self.scratch.extend_from_slice(&self.ring[self.next..]);
            self.scratch.extend_from_slice(&self.ring[..self.next]);
            let s = amplitude_spectrum(&self.scratch, self.fs);
            match self.acc.as_mut() {
                None => self.acc = Some(s),
                Some(a) => {
                    for (p, q) in a.amplitude.iter_mut().zip(&s.amplitude) {
                        *p += q;
                    }
                }
            }
            self.count += 1;
        }
    }

    /// The average of the segments fed (the spectrum of all samples when not one segment
    /// was complete, as [`averaged_spectrum`]).
    pub fn finish(&self) -> Spectrum {
        let mut a = match &self.acc {
            Some(a) => a.clone(),
            None => amplitude_spectrum(&self.ring, self.fs),
        };
        if self.count > 1 {
            for p in a.amplitude.iter_mut() {
                *p /= self.count as f64;
            }
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinusoid_amplitude_and_frequency_are_recovered() {
        let fs = 51200.0;
        let x: Vec<f64> = (0..8192)
            .map(|i| 3.0 * (2.0 * std::f64::consts::PI * 7200.0 * i as f64 / fs).sin() + 1.0)
            .collect();
        let s = amplitude_spectrum(&x, fs);
        let (f, _) = s.peak_in(1000.0, 20000.0).unwrap();
        assert!((f - 7200.0).abs() < 0.2 * s.resolution_hz, "{f}");
        // Hann scalloping loss at most 1.42 dB off-bin
        let a = s.amplitude_near(7200.0, 1);
        assert!(a > 3.0 * 0.84 && a < 3.0 * 1.001, "{a}");
    }

    /// The streaming average equals the batch one bit for bit (the same segments, summed in
    /// the same order) for lengths that are and are not a whole number of half segments,
    /// and for a signal shorter than the segment.
    #[test]
    fn streaming_average_equals_the_batch_average() {
        let fs = 51200.0;
        for (len, segment) in [(5000, 1024), (4096, 1024), (777, 100), (50, 64), (3, 64)] {
            let x: Vec<f64> = (0..len)
                .map(|i| (0.37 * i as f64).sin() + 0.2 * (1.9 * i as f64).cos())
                .collect();
            let batch = averaged_spectrum(&x, fs, segment);
            let mut s = AveragedSpectrum::new(fs, segment, len);
            for &v in &x {
                s.push(v);
            }
            let stream = s.finish();
            assert_eq!(stream.frequency_hz, batch.frequency_hz, "{len} {segment}");
            assert_eq!(stream.amplitude, batch.amplitude, "{len} {segment}");
        }
    }
}
