"""ECO-HC settings: one frozen model holding the published OTB hand-crafted defaults."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class EcoSettings(BaseModel):
    """Every parameter of the ECO-HC tracker (defaults: the OTB-HC reference settings).

    Variants are derived with ``settings.model_copy(update={...})``.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    # --- features -----------------------------------------------------------------------------
    hog_cell_size: int = Field(6, ge=2, description="fHOG cell size in pixels of the resampled search patch.")
    hog_orientations: int = Field(
        9, ge=2, description="Contrast-insensitive orientations of fHOG (gives 2n + n + 4 = 31 channels for n = 9).")
    hog_clip: float = Field(0.2, gt=0, description="Clipping value of the block-normalised fHOG histograms.")
    hog_projected_dim: int = Field(10, ge=1, description="Channels of fHOG after the learned projection (31 -> 10).")
    cn_cell_size: int = Field(
        4, ge=1, description="Cell size (pixels) over which the Color Names / intensity table values are averaged.")
    cn_projected_dim: int = Field(
        3, ge=1, description="Channels of Color Names (10) or of the grey intensity table (5) after projection.")
    normalize_features: bool = Field(
        True,
        description="Scale each feature map so its mean squared value is 1 "
                    "(ECO's size- and dimension-normalisation with power 2).")

    # --- search region ------------------------------------------------------------------------
    search_area_scale: float = Field(
        4.0, gt=1, description="Side of the square search region relative to sqrt(target area).")
    min_image_sample_size: float = Field(
        150.0**2, gt=0, description="Lower bound (pixels^2) of the resampled search patch area.")
    max_image_sample_size: float = Field(
        200.0**2, gt=0, description="Upper bound (pixels^2) of the resampled search patch area.")

    # --- detection ----------------------------------------------------------------------------
    newton_iterations: int = Field(
        5, ge=0, description="Newton iterations refining the response peak found by grid search.")
    refinement_iterations: int = Field(
        1, ge=1, description="Detection passes per frame, each re-centred on the previous estimate.")

    # --- learning -----------------------------------------------------------------------------
    output_sigma_factor: float = Field(
        1.0 / 16.0, gt=0, description="Width of the Gaussian label relative to sqrt(target area).")
    learning_rate: float = Field(
        0.007, gt=0, lt=1, description="Weight of a new sample in the sample space (and of the sample energy update).")
    num_samples: int = Field(30, ge=1, description="Components of the generative sample space (GMM).")
    train_gap: int = Field(
        5, ge=0, description="Learn calls skipped between two filter optimisations (5: train every 6th).")
    skip_after_frame: int = Field(
        10, ge=0, description="Train on every learn call until this many frames have been learned.")

    # --- factorised convolution ---------------------------------------------------------------
    projection_reg: float = Field(
        1e-6, ge=0, description="Tikhonov weight on the projection matrix in the joint first-frame optimisation.")

    # --- conjugate gradient -------------------------------------------------------------------
    cg_iterations: int = Field(5, ge=1, description="Warm-started CG iterations per filter update.")
    init_cg_iterations: int = Field(200, ge=1, description="Total CG iterations of the first-frame joint optimisation.")
    init_gauss_newton_iterations: int = Field(
        10, ge=1, description="Gauss-Newton iterations of the first-frame joint optimisation (CG split evenly).")
    cg_forgetting_rate: float = Field(
        50.0, ge=0,
        description="Forgetting of the warm-start CG direction: rho is divided by (1 - learning_rate)^rate.")
    precond_data_param: float = Field(
        0.75, ge=0, le=1, description="Preconditioner mix of per-channel sample energy vs. its channel mean.")
    precond_reg_param: float = Field(
        0.25, ge=0, le=1, description="Preconditioner weight of the regularisation energy.")
    precond_proj_param: float = Field(60.0, gt=0, description="Preconditioner scale of the projection-matrix unknowns.")

    # --- spatial regularisation ---------------------------------------------------------------
    reg_window_min: float = Field(1e-4, gt=0, description="Regularisation weight at the target centre.")
    reg_window_edge: float = Field(4e-3, gt=0, description="Regularisation weight at the target boundary.")
    reg_window_power: float = Field(
        2.0, gt=0, description="Exponent of the regularisation window's growth away from the target.")
    reg_sparsity_threshold: float = Field(
        0.05, ge=0, lt=1,
        description="Fourier coefficients of the window below this fraction of the largest are dropped.")

    # --- interpolation ------------------------------------------------------------------------
    interpolation_bicubic_a: float = Field(
        -0.75, description="Parameter a of the bicubic kernel interpolating features into the continuous domain.")

    # --- scale filter (fDSST) -----------------------------------------------------------------
    scale_filter_scales: int = Field(17, ge=3, description="Scales sampled by the scale filter.")
    scale_interp_scales: int = Field(33, ge=3, description="Scales the scale response is interpolated to.")
    scale_step: float = Field(1.02, gt=1, description="Scale step between two interpolated scales.")
    scale_sigma_factor: float = Field(
        1.0 / 16.0, gt=0, description="Width of the scale label relative to the interpolated scale count.")
    scale_learning_rate: float = Field(0.025, gt=0, lt=1, description="Running-average rate of the scale filter model.")
    scale_model_max_area: float = Field(
        32.0 * 16.0, gt=0, description="Maximum area (pixels^2) of the resampled target in scale samples.")
    scale_hog_cell_size: int = Field(4, ge=2, description="fHOG cell size of the scale samples.")
    scale_parabolic_refinement: bool = Field(
        True,
        description="Refine the scale maximum by a parabola through its two interpolated neighbours (the reference "
                    "OTB_HC do_poly_interp = true; the vertex stays within half a step). On: on the nine OTB targets, "
                    "each run from three first boxes shifted by 1 px (python -m lab.tracker.sweep), the mean success "
                    "AUC is 0.646 against 0.625 with the maximum alone, higher from every shifted box, and Soccer no "
                    "longer collapses (0.48 against 0.27); Football1 and Jogging-2 lose 0.02-0.03 (docs/tracker.md).")
    scale_area_prefilter: bool = Field(
        False,
        description="Area-average the region of the scale samples to the model size before the 17 bilinear warps "
                    "(the reference resizes with area averaging; a direct bilinear warp of a large box skips "
                    "pixels). Off: no consistent change on the nine OTB targets (docs/tracker.md).")
    scale_lambda: float = Field(1e-2, gt=0, description="Regularisation of the scale filter denominator.")
    scale_check_every: int = Field(
        0, ge=0,
        description="Every N-th tracked frame, also run the translation filter on search samples at the current "
                    "scale times 1/scale_check_step and scale_check_step (the reference's use_scale_filter = false "
                    "way, which judges size with the context around the target); the best score's scale and sample "
                    "win, and the scale filter estimates only when the unscaled sample wins. 0 (off) by default: on "
                    "the nine OTB targets from three first boxes shifted by 1 px (python -m lab.tracker.sweep) every "
                    "3rd frame gives a mean success AUC of 0.645 against 0.646 off (Girl +0.15, Surfer +0.03, "
                    "Football1 +0.02, Soccer -0.20), at +27 % CPU; session 9's single run (0.674) was the luckiest "
                    "of the three boxes (docs/tracker.md).")
    scale_check_step: float = Field(1.02, gt=1, description="Scale factor between the samples of the scale check.")
    scale_check_filter: bool = Field(
        True,
        description="Let the scale filter estimate on a check frame when the unscaled sample wins; False skips it "
                    "there (the check alone decides the scale on those frames). True: with False, every 3rd frame, "
                    "the shifted-box mean is 0.638 (0.684 from the unshifted box alone), Football1 falls to 0.38, "
                    "and it saves only 2 % of CPU (docs/tracker.md).")

    # --- runtime ------------------------------------------------------------------------------
    num_threads: int | None = Field(
        1, ge=1,
        description="Threads for BLAS and OpenCV, set process-wide when a tracker is created; "
                    "None leaves the pools alone.")
