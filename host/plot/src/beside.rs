//! Two figures side by side in one picture ([`Beside`]): the left one at its own size, the
//! right one after it, both at the top (the two Pareto fronts of `inhand explore --plot`).

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{Figure, Result};

/// `left` and `right` drawn next to each other.
#[derive(Debug, Clone, PartialEq)]
pub struct Beside<A, B> {
    pub left: A,
    pub right: B,
}

impl<A: Figure, B: Figure> Figure for Beside<A, B> {
    fn size(&self) -> (u32, u32) {
        let ((wa, ha), (wb, hb)) = (self.left.size(), self.right.size());
        (wa + wb, ha.max(hb))
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()> {
        root.fill(&WHITE).map_err(|e| crate::PlotError::Draw {
            what: "the figure",
            detail: e.to_string(),
        })?;
        let (wa, ha) = self.left.size();
        let (_, hb) = self.right.size();
        let (l, r) = root.split_horizontally(wa);
        self.left.draw(l.shrink((0, 0), (wa, ha)))?;
        self.right.draw(r.shrink((0, 0), (self.right.size().0, hb)))
    }
}
