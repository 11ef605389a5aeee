//! The figures of the paper that `reproduce` draws (Fig. 5–12), as data: which runs (trial 0 of an experiment
//! and controller) go on which figure.

/// One figure.
#[derive(Debug, Clone, Copy)]
pub struct FigureSpec {
    /// File name.
    pub file: &'static str,
    /// Title.
    pub title: &'static str,
    /// (experiment, controller, legend label) of each run drawn.
    pub parts: &'static [(&'static str, &'static str, &'static str)],
    /// Draw θ_a and shade the modes.
    pub shade: bool,
}

/// Fig. 5–12.
pub const FIGURES: &[FigureSpec] = &[
    FigureSpec {
        file: "fig05-free.png",
        title: "Fig. 5: no obstacle, SMART and SMC",
        parts: &[("free", "smart", "SMART"), ("free", "smc", "SMC")],
        shade: false,
    },
    FigureSpec {
        file: "fig06-stiff-smc.png",
        title: "Fig. 6: SMC, stiff obstacle",
        parts: &[("stiff", "smc", "SMC")],
        shade: false,
    },
    FigureSpec {
        file: "fig07-stiff-smart.png",
        title: "Fig. 7: SMART, stiff obstacle (compliance red, recovery blue)",
        parts: &[("stiff", "smart", "SMART")],
        shade: true,
    },
    FigureSpec {
        file: "fig08-grape.png",
        title: "Fig. 8: compliant obstacle (grape), SMART and SMC",
        parts: &[("grape", "smart", "SMART"), ("grape", "smc", "SMC")],
        shade: true,
    },
    FigureSpec {
        file: "fig09-k_sf.png",
        title: "Fig. 9: stiff obstacle, k_sf = 10, 50, 100",
        parts: &[
            ("sweep-k_sf-10", "smart", "k_sf 10"),
            ("sweep-k_sf-50", "smart", "k_sf 50"),
            ("sweep-k_sf-100", "smart", "k_sf 100"),
        ],
        shade: false,
    },
    FigureSpec {
        file: "fig10-k_w.png",
        title: "Fig. 10: stiff obstacle, k_w = 1, 5, 20",
        parts: &[
            ("sweep-k_w-1", "smart", "k_w 1"),
            ("sweep-k_w-5", "smart", "k_w 5"),
            ("sweep-k_w-20", "smart", "k_w 20"),
        ],
        shade: false,
    },
    FigureSpec {
        file: "fig11-eta.png",
        title: "Fig. 11: no obstacle, eta = 0.1, 10, 100",
        parts: &[
            ("sweep-eta-0.1", "smart", "eta 0.1"),
            ("sweep-eta-10", "smart", "eta 10"),
            ("sweep-eta-100", "smart", "eta 100"),
        ],
        shade: false,
    },
    FigureSpec {
        file: "fig12-lambda.png",
        title: "Fig. 12: no obstacle, lambda = 0.1, 10, 100",
        parts: &[
            ("sweep-lambda-0.1", "smart", "lambda 0.1"),
            ("sweep-lambda-10", "smart", "lambda 10"),
            ("sweep-lambda-100", "smart", "lambda 100"),
        ],
        shade: false,
    },
];
