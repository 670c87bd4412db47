//! Observation layouts and the writer that fills them. A layout is a list of named terms;
//! writers name each term as they start it, so a layout can be checked against its writer
//! ([`ObsWriter::markers`]: every value of a term is the term's position in the layout,
//! found by the name the writer gave).

/// One named slice of the observation vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Term {
    pub name: &'static str,
    pub size: usize,
    /// Not sensed by a real DeltaHand (dropped with `privileged=False`).
    pub privileged: bool,
}

impl Term {
    pub const fn public(name: &'static str, size: usize) -> Term {
        Term {
            name,
            size,
            privileged: false,
        }
    }
    pub const fn privileged(name: &'static str, size: usize) -> Term {
        Term {
            name,
            size,
            privileged: true,
        }
    }
}

/// Which of a task's terms a call of [`super::Task::observe`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    Public,
    Privileged,
}

/// Writes an observation term by term, in layout order.
pub struct ObsWriter<'a> {
    buf: &'a mut [f32],
    layout: &'a [Term],
    pos: usize,
    next: usize,
    start: usize,
    /// Marker mode: write each term's layout position (+1) instead of its values.
    marker: Option<f32>,
}

impl<'a> ObsWriter<'a> {
    pub fn new(buf: &'a mut [f32], layout: &'a [Term]) -> Self {
        Self {
            buf,
            layout,
            pos: 0,
            next: 0,
            start: 0,
            marker: None,
        }
    }

    /// A writer whose every value of a term is 1 + the position in `layout` of the term
    /// named as the writer starts it (0 for a name not in the layout).
    pub fn markers(buf: &'a mut [f32], layout: &'a [Term]) -> Self {
        let mut w = Self::new(buf, layout);
        w.marker = Some(0.0);
        w
    }

    /// Start term `name` (the next of the layout).
    pub fn term(&mut self, name: &'static str) {
        self.close();
        if self.marker.is_some() {
            let k = self.layout.iter().position(|t| t.name == name);
            self.marker = Some(k.map_or(0.0, |k| (k + 1) as f32));
        }
        debug_assert_eq!(
            self.layout.get(self.next).map(|t| t.name),
            Some(name),
            "observation term {} written out of layout order",
            name
        );
        self.start = self.pos;
        self.next += 1;
    }

    #[inline]
    pub fn put(&mut self, v: f64) {
        self.buf[self.pos] = self.marker.unwrap_or(v as f32);
        self.pos += 1;
    }

    pub fn put_all(&mut self, vs: impl IntoIterator<Item = f64>) {
        for v in vs {
            self.put(v);
        }
    }

    fn close(&self) {
        if self.next > 0 {
            debug_assert_eq!(
                self.pos - self.start,
                self.layout[self.next - 1].size,
                "observation term {} has the wrong size",
                self.layout[self.next - 1].name
            );
        }
    }

    /// Check that every term was written.
    pub fn finish(self) {
        self.close();
        debug_assert_eq!(self.next, self.layout.len(), "observation terms missing");
        debug_assert_eq!(self.pos, self.buf.len(), "observation size");
    }
}
