// Nearest-neighbour upsampling by 2 (Fast Reactive Grasping section III-C-1; design.md section 5;
// `sim::pool::UpsampleUnit`).
//
// One output pixel per cycle on all planes, 2H x 2W cycles. Output pixel (y, x) is input
// pixel (y / 2, x / 2): its read is issued the cycle before (the first in the start cycle,
// the previous layer's last cycle) and the read data is written straight through. The read
// address is kept as a row base (y / 2) * W plus x / 2, so no multiplier is needed.

module upsample_unit #(
    parameter AW = 13,
    parameter PLANES = 12,
    parameter WW = 7,
    parameter HW = 7
) (
    input  wire                clk,
    input  wire                rst,
    input  wire                start,
    input  wire [2:0]          start_src,
    input  wire [2:0]          start_dst,
    input  wire [HW-1:0]       start_h,
    input  wire [WW-1:0]       start_w,
    input  wire [8*PLANES-1:0] bus,
    output wire                last,
    output reg  [2:0]          src,
    output wire [PLANES-1:0]   rd_planes,
    output wire [AW-1:0]       rd_addr,
    output reg  [2:0]          dst,
    output wire [PLANES-1:0]   wr_planes,
    output wire [AW-1:0]       wr_addr,
    output wire [8*PLANES-1:0] wr_data
);
    reg busy;
    // Input size; output coordinates of the pixel written this cycle.
    reg [HW-1:0] h;
    reg [WW-1:0] w;
    reg [HW:0] y;
    reg [WW:0] x;
    reg [AW-1:0] base, wr_count;

    wire row_end = x == {w, 1'b0} - 1'b1;
    assign last = busy && row_end && y == {h, 1'b0} - 1'b1;

    // Coordinates and row base of the next output pixel.
    wire [WW:0] x_next = row_end ? {(WW+1){1'b0}} : x + 1'b1;
    wire [AW-1:0] base_next = (row_end && y[0]) ? base + w : base;

    assign rd_planes = (start || (busy && !last)) ? {PLANES{1'b1}} : {PLANES{1'b0}};
    assign rd_addr = start ? {AW{1'b0}} : base_next + x_next[WW:1];
    assign wr_planes = busy ? {PLANES{1'b1}} : {PLANES{1'b0}};
    assign wr_addr = wr_count;
    assign wr_data = bus;

    always @(posedge clk) begin
        if (rst) begin
            busy <= 1'b0;
        end else if (start) begin
`ifndef SYNTHESIS
            if (busy && !last) begin
                $display("FAIL: upsample layer started while busy");
                $finish;
            end
`endif
            src <= start_src;
            dst <= start_dst;
            h <= start_h;
            w <= start_w;
            busy <= 1'b1;
            x <= 0;
            y <= 0;
            base <= 0;
            wr_count <= 0;
        end else if (busy) begin
            if (last) busy <= 1'b0;
            x <= x_next;
            if (row_end) y <= y + 1'b1;
            base <= base_next;
            wr_count <= wr_count + 1'b1;
        end
    end
endmodule
