// The accelerator top level (Fast Reactive Grasping section III-C, Fig. 4; design.md section 5;
// `sim::accel::Accelerator`): the program control, the convolution, pooling and upsampling
// units, the weight registers, the link receiver and the seven block-RAM banks (five camera
// banks of 3 planes, two working banks of 12 planes; 39 planes of H x W bytes).
//
// One cycle, in the simulator's tick order (all paths run forward):
//   registered status (shadow full, the units' last-cycle decodes) -> program control (stall,
//   swap, unit starts, layer end) -> datapath units on the read data their banks latched at
//   the last edge -> bank requests -> link receiver (`accept` = the shadow is free after
//   this edge) -> weight registers (swap, then the link's byte).
// Every bank's read and write port is steered to the unit that addresses it; at most one unit
// reads or writes a bank in a cycle (checked in simulation, as the simulator does).
//
// Outside the inference: the camera interface writes a frame (R, G, B planes of one pixel per
// cycle) into a camera bank, and the result port reads the logit plane (plane 0 of working
// bank 0, written by conv5) with one cycle of latency.

module accelerator #(
    parameter W = 88,
    parameter H = 72,
    parameter CAM_BANKS = 5,
    parameter AW = $clog2(W * H)
) (
    input  wire          clk,
    input  wire          rst,
    // Control.
    input  wire          start,
    input  wire [2:0]    camera,
    output wire          running,
    output wire          done,
    output wire [3:0]    step,
    output wire [3:0]    pass,
    output wire          stall,
    output wire          swap,
    output wire          pass_done,
    output wire          layer_done,
    output wire          shadow_full,
    // Camera interface.
    input  wire          cam_we,
    input  wire [2:0]    cam_bank,
    input  wire [AW-1:0] cam_addr,
    input  wire [23:0]   cam_rgb,
    // Microcontroller link.
    input  wire [7:0]    header_slots,
    output wire          link_req,
    input  wire          link_stb,
    input  wire [7:0]    link_data,
    output wire          link_busy,
    // Result port.
    input  wire          res_en,
    input  wire [AW-1:0] res_addr,
    output wire [7:0]    res_logit
);
    localparam DEPTH = W * H;
    localparam WW = $clog2(W + 4);
    localparam HW = $clog2(H + 2);
    localparam LANES = 12;
    localparam BANKS = CAM_BANKS + 2;
    localparam RECORDS = 43;

    // ---- Program control ----------------------------------------------------------------------
    wire conv_last, pool_last, up_last;
    wire conv_start, pool_start, up_start;
    wire [3:0] start_cin;
    wire start_relu;
    wire [2:0] start_src, start_dst;
    wire [HW-1:0] start_h;
    wire [WW-1:0] start_w;

    program_control #(.W(W), .H(H), .CAM_BANKS(CAM_BANKS), .WW(WW), .HW(HW)) u_pc (
        .clk(clk),
        .rst(rst),
        .start(start),
        .camera(camera),
        .shadow_full(shadow_full),
        .conv_last(conv_last),
        .pool_last(pool_last),
        .up_last(up_last),
        .running(running),
        .done(done),
        .step(step),
        .pass(pass),
        .stall(stall),
        .swap(swap),
        .pass_done(pass_done),
        .layer_done(layer_done),
        .conv_start(conv_start),
        .pool_start(pool_start),
        .up_start(up_start),
        .start_cin(start_cin),
        .start_relu(start_relu),
        .start_src(start_src),
        .start_dst(start_dst),
        .start_h(start_h),
        .start_w(start_w)
    );

    // A new inference empties the shadow register and restarts the link's record count.
    wire clear = rst || (start && !running);

    // ---- Bank read data -----------------------------------------------------------------------
    wire [8*LANES*BANKS-1:0] douts;
    wire [2:0] conv_src, pool_src, up_src;
    wire [8*LANES-1:0] conv_bus = douts[8*LANES*conv_src +: 8*LANES];
    wire [8*LANES-1:0] pool_bus = douts[8*LANES*pool_src +: 8*LANES];
    wire [8*LANES-1:0] up_bus = douts[8*LANES*up_src +: 8*LANES];
    wire [895:0] weights;

    // ---- Datapath units -----------------------------------------------------------------------
    wire [2:0] conv_dst, pool_dst, up_dst;
    wire [LANES-1:0] conv_rd, conv_wr, pool_rd, pool_wr, up_rd, up_wr;
    wire [AW-1:0] conv_raddr, conv_waddr, pool_raddr, pool_waddr, up_raddr, up_waddr;
    wire [8*LANES-1:0] conv_wdata, pool_wdata, up_wdata;

    conv_unit #(.W(W), .AW(AW), .LANES(LANES), .WW(WW), .HW(HW)) u_conv (
        .clk(clk),
        .rst(rst),
        .start(conv_start),
        .start_feature(pass),
        .start_cin(start_cin),
        .start_relu(start_relu),
        .start_src(start_src),
        .start_dst(start_dst),
        .start_h(start_h),
        .start_w(start_w),
        .bus(conv_bus),
        .weights(weights),
        .last(conv_last),
        .src(conv_src),
        .rd_planes(conv_rd),
        .rd_addr(conv_raddr),
        .dst(conv_dst),
        .wr_planes(conv_wr),
        .wr_addr(conv_waddr),
        .wr_data(conv_wdata)
    );

    pool_unit #(.W(W), .AW(AW), .PLANES(LANES), .WW(WW), .HW(HW)) u_pool (
        .clk(clk),
        .rst(rst),
        .start(pool_start),
        .start_src(start_src),
        .start_dst(start_dst),
        .start_h(start_h),
        .start_w(start_w),
        .bus(pool_bus),
        .last(pool_last),
        .src(pool_src),
        .rd_planes(pool_rd),
        .rd_addr(pool_raddr),
        .dst(pool_dst),
        .wr_planes(pool_wr),
        .wr_addr(pool_waddr),
        .wr_data(pool_wdata)
    );

    upsample_unit #(.AW(AW), .PLANES(LANES), .WW(WW), .HW(HW)) u_up (
        .clk(clk),
        .rst(rst),
        .start(up_start),
        .start_src(start_src),
        .start_dst(start_dst),
        .start_h(start_h),
        .start_w(start_w),
        .bus(up_bus),
        .last(up_last),
        .src(up_src),
        .rd_planes(up_rd),
        .rd_addr(up_raddr),
        .dst(up_dst),
        .wr_planes(up_wr),
        .wr_addr(up_waddr),
        .wr_data(up_wdata)
    );

    // The pooling and upsampling units request in their start cycle, from the start command.
    wire [2:0] pool_rbank = pool_start ? start_src : pool_src;
    wire [2:0] up_rbank = up_start ? start_src : up_src;

    // ---- Banks --------------------------------------------------------------------------------
    wire res_rd = res_en && !running;
    localparam [2:0] RES_BANK = CAM_BANKS;

    genvar b;
    generate
        for (b = 0; b < BANKS; b = b + 1) begin : g_bank
            localparam PLANES = b < CAM_BANKS ? 3 : LANES;
            localparam [LANES-1:0] OUTSIDE = ~((1 << PLANES) - 1);
            wire [LANES-1:0] c_rd = conv_src == b ? conv_rd : {LANES{1'b0}};
            wire [LANES-1:0] p_rd = pool_rbank == b ? pool_rd : {LANES{1'b0}};
            wire [LANES-1:0] u_rd = up_rbank == b ? up_rd : {LANES{1'b0}};
            wire [LANES-1:0] r_rd = (RES_BANK == b && res_rd) ? {{(LANES-1){1'b0}}, 1'b1} : {LANES{1'b0}};
            wire [LANES-1:0] re = c_rd | p_rd | u_rd | r_rd;
            wire [AW-1:0] raddr = |c_rd ? conv_raddr : |p_rd ? pool_raddr : |u_rd ? up_raddr : res_addr;
            wire [LANES-1:0] c_wr = conv_dst == b ? conv_wr : {LANES{1'b0}};
            wire [LANES-1:0] p_wr = pool_dst == b ? pool_wr : {LANES{1'b0}};
            wire [LANES-1:0] u_wr = up_dst == b ? up_wr : {LANES{1'b0}};
            wire [LANES-1:0] we;
            wire [AW-1:0] waddr;
            wire [8*LANES-1:0] din;
            wire [8*PLANES-1:0] dout;
            if (b < CAM_BANKS) begin : g_camera
                assign we = (cam_we && cam_bank == b) ? {{(LANES-3){1'b0}}, 3'b111} : {LANES{1'b0}};
                assign waddr = cam_addr;
                assign din = {{(8*LANES-24){1'b0}}, cam_rgb};
                assign douts[8*LANES*b +: 8*LANES] = {{(8*LANES-24){1'b0}}, dout};
            end else begin : g_work
                assign we = c_wr | p_wr | u_wr;
                assign waddr = |c_wr ? conv_waddr : |p_wr ? pool_waddr : up_waddr;
                assign din = |c_wr ? conv_wdata : |p_wr ? pool_wdata : up_wdata;
                assign douts[8*LANES*b +: 8*LANES] = dout;
            end
            bram_bank #(.PLANES(PLANES), .DEPTH(DEPTH), .AW(AW)) u_bank (
                .clk(clk),
                .re(re[PLANES-1:0]),
                .raddr(raddr),
                .dout(dout),
                .we(we[PLANES-1:0]),
                .waddr(waddr),
                .din(din[8*PLANES-1:0])
            );
`ifndef SYNTHESIS
            always @(posedge clk) begin
                if ((c_rd & p_rd) != 0 || (c_rd & u_rd) != 0 || (p_rd & u_rd) != 0) begin
                    $display("FAIL: bank %0d: one plane read by two units in one cycle", b);
                    $finish;
                end
                if ((|c_wr) + (|p_wr) + (|u_wr) > 1) begin
                    $display("FAIL: bank %0d: two writes in one cycle", b);
                    $finish;
                end
                if ((re[PLANES-1:0] & we[PLANES-1:0]) != 0 && raddr == waddr) begin
                    $display("FAIL: bank %0d reads and writes address %0d in one cycle", b, raddr);
                    $finish;
                end
                if ((re != 0 && raddr >= DEPTH) || (we != 0 && waddr >= DEPTH)
                        || (re & OUTSIDE) != 0 || (we & OUTSIDE) != 0) begin
                    $display("FAIL: bank %0d: access outside the bank", b);
                    $finish;
                end
            end
`endif
        end
    endgenerate

    assign res_logit = douts[8*LANES*CAM_BANKS +: 8];

    // ---- Link receiver and weight registers ---------------------------------------------------
    wire accept = running && (swap || !shadow_full);
    wire byte_stb;
    wire [7:0] byte_data;

    mcu_link #(.RECORDS(RECORDS)) u_link (
        .clk(clk),
        .clear(clear),
        .accept(accept),
        .header_slots(header_slots),
        .req(link_req),
        .stb(link_stb),
        .data(link_data),
        .byte_stb(byte_stb),
        .byte_data(byte_data),
        .busy(link_busy)
    );

    weight_regs u_weights (
        .clk(clk),
        .clear(clear),
        .swap(swap),
        .byte_stb(byte_stb),
        .byte_data(byte_data),
        .shadow_full(shadow_full),
        .active(weights)
    );
endmodule
