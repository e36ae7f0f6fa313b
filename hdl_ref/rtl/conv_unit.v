// The convolution unit (Fast Reactive Grasping section III-C-1, Fig. 5; design.md sections 3 and 5;
// `sim::conv`): 12 lanes x 9 taps = 108 DSP48E1, one output pixel of one output feature per
// cycle. One pass computes one output feature over the whole map with the active weights.
//
// A pass streams H + 1 rows of W + 3 cycles (a turnaround cycle, then W + 2 column entries:
// left padding, the W pixels, right padding); the read of pixel x is issued one cycle before
// its entry (synchronous BRAM). The start cycle is row 0's turnaround. When entry e >= 2 of
// row r >= 1 shifts into the window register, the window is centred on output pixel
// (r - 1, e - 2), which enters the pipeline. Stages and their latencies (the defaults of
// `sim::config::PipelineStages`, 24 cycles from the window register to the write):
//   multiply 4 (DSP A1/A2 + B1/B2, M, P) - tap adder tree 4 (9 -> 5 -> 3 -> 2 -> 1)
//   - lane adder tree 4 (12 -> 6 -> 3 -> 2 -> 1) - bias 2 (bias << bias_shift, add)
//   - round 1 - shift 5 (one barrel-shifter level per bit of out_shift) - saturate 2
//   (compare, select) - write 2 (output register, then the bank's write at the next edge).
// So a pass is (H + 1)(W + 3) + 24 cycles (6,667 at 72x88, 499 at 18x22), and the pipeline
// has drained when the next pass swaps the weights. Outputs are written in raster order, so
// the write address is a counter; so is the read address.
//
// Test-only fault injection (`INHAND_FAULT`, never in synthesis): with `+fault_round` the round
// stage adds nothing (wrong values), with `+fault_drain` a pass lasts one cycle longer (wrong
// cycle counts). The co-simulation tests use it to show that their comparison can fail.

module conv_unit #(
    parameter W = 88,
    parameter AW = 13,
    parameter LANES = 12,
    parameter WW = 7,
    parameter HW = 7
) (
    input  wire                clk,
    input  wire                rst,
    // Program control's start command (the pass's first cycle).
    input  wire                start,
    input  wire [3:0]          start_feature,
    input  wire [3:0]          start_cin,
    input  wire                start_relu,
    input  wire [2:0]          start_src,
    input  wire [2:0]          start_dst,
    input  wire [HW-1:0]       start_h,
    input  wire [WW-1:0]       start_w,
    // The source bank's read data (latched at the last edge) and the active weight record.
    input  wire [8*LANES-1:0]  bus,
    input  wire [8*112-1:0]    weights,
    output wire                last,
    output reg  [2:0]          src,
    output wire [LANES-1:0]    rd_planes,
    output wire [AW-1:0]       rd_addr,
    output reg  [2:0]          dst,
    output wire [LANES-1:0]    wr_planes,
    output wire [AW-1:0]       wr_addr,
    output wire [8*LANES-1:0]  wr_data
);
    reg busy;
    localparam TAPS = 9;
    localparam [5:0] LAT = 6'd24;
    // Register levels after the window register up to the output register.
    localparam LEVELS = LAT - 1;

`ifdef INHAND_FAULT
    reg fault_round, fault_drain;
    initial begin
        fault_round = $test$plusargs("fault_round");
        fault_drain = $test$plusargs("fault_drain");
    end
    wire [5:0] drain_last = fault_drain ? LAT : LAT - 6'd1;
`else
    wire [5:0] drain_last = LAT - 6'd1;
`endif

    // ---- Pass registers and stream counters -------------------------------------------------
    reg [3:0] feature, cin;
    reg relu;
    reg [HW-1:0] h;
    reg [WW-1:0] w;
    reg streaming, draining;
    reg [WW-1:0] k;
    reg [HW-1:0] row;
    reg [5:0] drain;
    reg [AW-1:0] rd_count, wr_count;
    reg [LEVELS-1:0] vpipe;

    wire entry = busy && streaming && k != 0;
    wire [WW-1:0] e = k - 1'b1;
    wire px_valid = row < h && k >= 2 && {1'b0, k} <= {1'b0, w} + 1'b1;
    wire item = row >= 1 && k >= 3;
    wire rd = busy && streaming && row < h && k >= 1 && k <= w;
    wire wr = vpipe[LEVELS-1];

    assign last = busy && draining && drain == drain_last;

    always @(posedge clk) begin
        if (rst) begin
            busy <= 1'b0;
            streaming <= 1'b0;
            draining <= 1'b0;
        end else if (start) begin
`ifndef SYNTHESIS
            if (busy || vpipe != 0) begin
                $display("FAIL: conv pass of feature %0d started while the unit is busy", start_feature);
                $finish;
            end
`endif
            feature <= start_feature;
            cin <= start_cin;
            relu <= start_relu;
            src <= start_src;
            dst <= start_dst;
            h <= start_h;
            w <= start_w;
            busy <= 1'b1;
            streaming <= 1'b1;
            draining <= 1'b0;
            k <= 1;
            row <= 0;
            drain <= 0;
            rd_count <= 0;
            wr_count <= 0;
        end else if (busy) begin
            if (streaming) begin
                if ({1'b0, k} == {1'b0, w} + 2'd2) begin
                    k <= 0;
                    row <= row + 1'b1;
                    if (row == h) begin
                        streaming <= 1'b0;
                        draining <= 1'b1;
                    end
                end else begin
                    k <= k + 1'b1;
                end
            end else if (last) begin
                busy <= 1'b0;
                draining <= 1'b0;
`ifndef SYNTHESIS
                if (vpipe[LEVELS-2:0] != 0) begin
                    $display("FAIL: conv pass of feature %0d ended with values in flight", feature);
                    $finish;
                end
`endif
            end else begin
                drain <= drain + 1'b1;
            end
            if (rd) rd_count <= rd_count + 1'b1;
            if (wr) wr_count <= wr_count + 1'b1;
        end
    end

    // ---- Read requests: all lanes of the layer's inputs at one address ----------------------
    wire [LANES-1:0] lane_en;
    genvar l, t;
    generate
        for (l = 0; l < LANES; l = l + 1) begin : g_lane_en
            assign lane_en[l] = l < cin;
        end
    endgenerate
    assign rd_planes = rd ? lane_en : {LANES{1'b0}};
    assign rd_addr = rd_count;

    // ---- Line buffers and the 3x3 window ------------------------------------------------------
    wire [8*LANES-1:0] pixels;
    generate
        for (l = 0; l < LANES; l = l + 1) begin : g_pix
            assign pixels[8*l +: 8] = (px_valid && lane_en[l]) ? bus[8*l +: 8] : 8'd0;
        end
    endgenerate

    wire [8*LANES-1:0] up2, up1;
    line_buffers #(.LANES(LANES), .ENTRIES(W + 2), .EW(WW)) u_lines (
        .clk(clk),
        .shift(entry),
        .entry(e),
        .row_ge1(row >= 1),
        .row_ge2(row >= 2),
        .pixels(pixels),
        .up2(up2),
        .up1(up1)
    );

    // Window columns kx = 0 (oldest) .. 2 (newest); in a column, row ky at [ky*8*LANES +: 8*LANES]
    // (ky = 0 two rows above, 2 the newest row), lane l at byte l of its row.
    reg [24*LANES-1:0] win0, win1, win2;
    reg v_win;
    always @(posedge clk) begin
        if (entry) begin
            win0 <= win1;
            win1 <= win2;
            win2 <= {pixels, up1, up2};
        end
    end
    always @(posedge clk) begin
        if (rst) begin
            v_win <= 1'b0;
            vpipe <= {LEVELS{1'b0}};
        end else begin
            v_win <= entry && item;
            vpipe <= {vpipe[LEVELS-2:0], v_win};
        end
    end

    // ---- Multiply (108 DSP48E1) and the tap adder trees ---------------------------------------
    wire [21*LANES-1:0] lane_sums;
    generate
        for (l = 0; l < LANES; l = l + 1) begin : g_lane
            wire [17*TAPS-1:0] p;
            for (t = 0; t < TAPS; t = t + 1) begin : g_tap
                // Tap t = ky * 3 + kx; record byte l * 9 + t (design.md section 4).
                wire [24*LANES-1:0] col = (t % 3 == 0) ? win0 : (t % 3 == 1) ? win1 : win2;
                dsp_mul u_dsp (
                    .clk(clk),
                    .pixel(col[(t / 3) * 8 * LANES + 8 * l +: 8]),
                    .weight(weights[8 * (l * TAPS + t) +: 8]),
                    .p(p[17*t +: 17])
                );
            end
            reg signed [20:0] s1_0, s1_1, s1_2, s1_3, s1_4, s2_0, s2_1, s2_2, s3_0, s3_1, s4;
            always @(posedge clk) begin
                s1_0 <= $signed(p[0*17 +: 17]) + $signed(p[1*17 +: 17]);
                s1_1 <= $signed(p[2*17 +: 17]) + $signed(p[3*17 +: 17]);
                s1_2 <= $signed(p[4*17 +: 17]) + $signed(p[5*17 +: 17]);
                s1_3 <= $signed(p[6*17 +: 17]) + $signed(p[7*17 +: 17]);
                s1_4 <= $signed(p[8*17 +: 17]);
                s2_0 <= s1_0 + s1_1;
                s2_1 <= s1_2 + s1_3;
                s2_2 <= s1_4;
                s3_0 <= s2_0 + s2_1;
                s3_1 <= s2_2;
                s4 <= s3_0 + s3_1;
            end
            assign lane_sums[21*l +: 21] = s4;
        end
    endgenerate

    // ---- Lane adder tree (12 -> 6 -> 3 -> 2 -> 1) ----------------------------------------------
    reg signed [24:0] l1_0, l1_1, l1_2, l1_3, l1_4, l1_5, l2_0, l2_1, l2_2, l3_0, l3_1, total;
    always @(posedge clk) begin
        l1_0 <= $signed(lane_sums[0*21 +: 21]) + $signed(lane_sums[1*21 +: 21]);
        l1_1 <= $signed(lane_sums[2*21 +: 21]) + $signed(lane_sums[3*21 +: 21]);
        l1_2 <= $signed(lane_sums[4*21 +: 21]) + $signed(lane_sums[5*21 +: 21]);
        l1_3 <= $signed(lane_sums[6*21 +: 21]) + $signed(lane_sums[7*21 +: 21]);
        l1_4 <= $signed(lane_sums[8*21 +: 21]) + $signed(lane_sums[9*21 +: 21]);
        l1_5 <= $signed(lane_sums[10*21 +: 21]) + $signed(lane_sums[11*21 +: 21]);
        l2_0 <= l1_0 + l1_1;
        l2_1 <= l1_2 + l1_3;
        l2_2 <= l1_4 + l1_5;
        l3_0 <= l2_0 + l2_1;
        l3_1 <= l2_2;
        total <= l3_0 + l3_1;
    end

    // ---- Bias, round, shift, saturate, write (design.md section 3) ---------------------------------
    wire signed [15:0] bias = weights[8*108 +: 16];
    wire [7:0] bias_shift = weights[8*110 +: 8];
    wire [7:0] out_shift = weights[8*111 +: 8];
    wire signed [31:0] bias_term = $signed({{16{bias[15]}}, bias}) <<< bias_shift[3:0];
    wire signed [31:0] round_term = (out_shift == 0) ? 32'sd0 : $signed(32'd1 << (out_shift[4:0] - 5'd1));
`ifdef INHAND_FAULT
    wire signed [31:0] round_used = fault_round ? 32'sd0 : round_term;
`else
    wire signed [31:0] round_used = round_term;
`endif
    wire signed [31:0] max_v = relu ? 32'sd255 : 32'sd127;
    wire signed [31:0] min_v = relu ? 32'sd0 : -32'sd128;

    reg signed [31:0] b_sum, b_term, acc_b, acc_r, sh1, sh2, sh3, sh4, sh5, s_v;
    reg s_hi, s_lo;
    reg [7:0] sat, out_byte;
    always @(posedge clk) begin
        b_sum <= total;
        b_term <= bias_term;
        acc_b <= b_sum + b_term;
        acc_r <= acc_b + round_used;
        sh1 <= out_shift[4] ? acc_r >>> 16 : acc_r;
        sh2 <= out_shift[3] ? sh1 >>> 8 : sh1;
        sh3 <= out_shift[2] ? sh2 >>> 4 : sh2;
        sh4 <= out_shift[1] ? sh3 >>> 2 : sh3;
        sh5 <= out_shift[0] ? sh4 >>> 1 : sh4;
        s_v <= sh5;
        s_hi <= sh5 > max_v;
        s_lo <= sh5 < min_v;
        sat <= s_hi ? max_v[7:0] : s_lo ? min_v[7:0] : s_v[7:0];
        out_byte <= sat;
    end

    assign wr_planes = wr ? ({{(LANES-1){1'b0}}, 1'b1} << feature) : {LANES{1'b0}};
    assign wr_addr = wr_count;
    assign wr_data = {LANES{out_byte}};
endmodule
